# Top-level driver. `make test` does every set-up step itself (Debian packages
# when root, .venv from requirements.txt, the firmware build) and runs all tests.
SHELL := /bin/bash
.DEFAULT_GOAL := help

PY        := .venv/bin/python
BUILD_DIR ?= build/firmware
BUILD_TYPE ?= Release
SCENARIO  ?= fig4_mdes_1
JOBS      ?= $(shell nproc)

.PHONY: help version setup build build-quiet test test-cpp test-py run describe clean spy foxglove bench soak campaign campaign-cluster compare robots compare-runs gallery mcap test-vcan test-vcan-qemu \
        paper spy-shot scenarios monitor view mjcf firmware-arm fuzz test-asan test-tsan faults faults-realtime

version:  ## the project's version (VERSION; every binary's --version prints it)
	@cat VERSION

help:  ## list the targets
	@grep -hE '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/:.*## /\t/' | expand -t 14

setup: .venv/.requirements.sha256  ## install Debian packages (root) and the pinned .venv
.venv/.requirements.sha256: requirements.txt pyproject.toml tools/apt-packages.txt tools/fuzz/apt-packages.txt tools/vcan/apt-packages.txt \
    firmware/arm/apt-packages.txt tools/bootstrap.sh tools/apt-install.sh
	bash tools/bootstrap.sh

# A build folder configured from another source folder (firmware/, before the root CMakeLists.txt)
# is configured again from scratch; what it built stays until rebuilt.
cmake_home = if [ -f $(1)/CMakeCache.txt ] && ! grep -qx "CMAKE_HOME_DIRECTORY:INTERNAL=$(abspath .)" $(1)/CMakeCache.txt; \
  then echo "$(1) was configured from another source folder: configuring it again"; rm -rf $(1)/CMakeCache.txt $(1)/CMakeFiles; fi

build: setup  ## configure and build the controller and the plant (CMake, Ninja)
	@$(call cmake_home,$(BUILD_DIR))
	cmake -S . -B $(BUILD_DIR) -G Ninja -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) \
	      -DPython3_EXECUTABLE=$(abspath $(PY)) >/dev/null
	cmake --build $(BUILD_DIR) -j $(JOBS)

# the same build, silent unless it fails (make run, make paper)
build-quiet: setup
	@out=$$($(MAKE) --no-print-directory build 2>&1) || { echo "$$out"; exit 1; }

test: build  ## every test: GoogleTest (ctest) and pytest
	$(MAKE) --no-print-directory test-cpp test-py

test-cpp: build
	cd $(BUILD_DIR) && ctest --output-on-failure -j $(JOBS)

# pytest in two passes (tests/conftest.py): two at a time, a module per worker, then the tests
# whose property depends on the machine's timing alone; both always run, either failing fails.
test-py: build
	@rc=0; \
	MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) $(PY) -m pytest -q -n $(JOBS) --dist loadscope -m "not serial" --durations=15 tests || rc=1; \
	MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) $(PY) -m pytest -q -m serial --durations=5 tests || rc=1; \
	exit $$rc

test-vcan: build  ## real SocketCAN: vcan0 in user-mode Linux, smoke + 1 s lockstep closed loop; skips, saying why, without UML
	bash tools/vcan/setup.sh uml || echo "test-vcan: Debian packages missing; the UML tests will skip"
	MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) $(PY) -m pytest -q -rs tests/vcan

test-vcan-qemu: build  ## the same tests in a QEMU guest of Debian's stock kernel (virtme-ng, ~450 MB of packages, slow)
	bash tools/vcan/setup.sh qemu || echo "test-vcan-qemu: Debian packages missing; the guest tests will skip"
	VCAN_HARNESS=qemu MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) $(PY) -m pytest -q -rs tests/vcan

describe: setup  ## print the resolved scenario and initial state (SCENARIO=...)
	$(PY) -m mic_sffr.plant describe --scenario $(SCENARIO)

scenarios:  ## list the scenarios (SCENARIO=NAME for make run) and make paper's runs (SCENARIO=CAMPAIGN.toml:RUN)
	@for f in scenarios/*.toml; do n=$$(basename $$f .toml); \
	  d=$$(sed -nE 's/^description *= *"(.*)"/\1/p' $$f | head -1); printf '%-22s %s\n' "$$n" "$$d"; done
	@echo; echo "one run of a campaign: SCENARIO=CAMPAIGN.toml:RUN (the runs of make paper):"
	@for f in campaigns/paper/*.toml; do $(PY) -m mic_sffr.experiments.campaign $$f --check | sed -nE "s#^  ([^ ]+) ([^ ]+) .*#  $$f:\1  (on \2)#p"; done

mjcf: build-quiet  ## write the plant's compiled MJCF of SCENARIO to stdout
	MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) $(PY) -m mic_sffr.plant mjcf --scenario $(SCENARIO) -o -

monitor: setup  ## terminal monitor of the running stack (joins its network namespace)
	tools/join-stack $(PY) -m mic_sffr.live.monitor

view: setup  ## replay a run's ground truth in MuJoCo's viewer (RUN_DIR=runs/..., needs a display)
	@test -n "$(RUN_DIR)" || { echo "make view: RUN_DIR=runs/<run folder> is required" >&2; exit 2; }
	MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) $(PY) -m mic_sffr.live.view_run $(RUN_DIR)

run: build-quiet  ## plant + controller + loggers in a netns (SCENARIO= MODE=lockstep|realtime DURATION= BUS=vcan0|udp RUN_DIR= CONTROLLER= FAULTS=rules)
	MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) $(if $(filter vcan0,$(BUS)),bash tools/vcan/with-vcan.sh) \
	  $(PY) -m mic_sffr.stack.run_stack --scenario $(SCENARIO) \
	  --mode $(or $(MODE),realtime) --bus $(or $(BUS),auto) --controller $(or $(CONTROLLER),auto) \
	  $(if $(DURATION),--duration $(DURATION)) $(if $(RUN_DIR),--run-dir $(RUN_DIR)) \
	  $(if $(FAULTS),--faults '$(FAULTS)')

# The paper's cases (Fig. 4 and Fig. 5) in every reading (verbatim, unsaturated, governor, Fig. 5
# torque sweep, trace experiments), each a lockstep run over the bus, then the report (mic_sffr/experiments/paper_run.py).
paper: build-quiet  ## Sec. 4 in both readings + governor + Fig. 5 sweep -> runs/paper/report.md, figures (PAPER_SETS= PAPER_REUSE=1 DURATION=)
	MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) $(PY) -m mic_sffr.experiments.paper_run --bus $(or $(BUS),auto) \
	  $(if $(PAPER_SETS),--sets $(PAPER_SETS)) $(if $(PAPER_REUSE),--reuse) $(if $(DURATION),--duration $(DURATION))

spy: build  ## lcm-spy decoding every channel (needs a display; LCM_URL=, MIC_NETNS_PID=)
	MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) bash tools/spy.sh

foxglove: build  ## the running stack live in Foxglove: a WebSocket server on ws://127.0.0.1:8765 (channels, the robot in 3D; FOXGLOVE_PORT=, FOXGLOVE_RATE_HZ=, MIC_NETNS_PID=)
	MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) tools/join-stack $(PY) -m mic_sffr.live.foxglove_bridge \
	  $(if $(FOXGLOVE_PORT),--port $(FOXGLOVE_PORT)) $(if $(FOXGLOVE_RATE_HZ),--rate-hz $(FOXGLOVE_RATE_HZ))

spy-shot: build  ## screenshot of lcm-spy on the running stack, else on one it starts (Xvfb) -> runs/spy-shot/lcm-spy.png (OUT=docs/lcm-spy.png renews the README's)
	MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) bash tools/spy_shot.sh

# Timing benchmark (issue 6): runs what exists, writes runs/bench/report.md. Bounded (a few
# minutes); BENCH_SECONDS=60 for the issue's 60 s real-time loop + cyclictest runs.
BENCH_SECONDS ?= 10
BENCH_PHYSICS_SECONDS ?= 20
bench: setup  ## timing benchmark -> runs/bench/report.md (BENCH_SECONDS=, BENCH_PHYSICS_SECONDS=, BENCH_VCAN_RT=PRIO: UML FIFO on the host)
	MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) $(PY) -m mic_sffr.bench.run --seconds $(BENCH_SECONDS) \
	    --physics-seconds $(BENCH_PHYSICS_SECONDS) --scenario $(SCENARIO) \
	    $(if $(BENCH_VCAN_RT),--vcan-host-rt $(BENCH_VCAN_RT))

# Cortex-M7 cross build of the core (firmware/arm), its QEMU replay against the host build,
# sizes, stack and instruction counts -> runs/arm/report.md (SCENARIO=, ARM_SECONDS=).
ARM_BUILD_DIR ?= build/arm
ARM_SECONDS ?= 20
firmware-arm: build  ## Cortex-M7 build + QEMU replay vs host -> runs/arm/report.md (SCENARIO=, ARM_SECONDS=)
	cmake -S firmware/arm/target -B $(ARM_BUILD_DIR) -G Ninja \
	  -DCMAKE_TOOLCHAIN_FILE=$(abspath firmware/arm/target/toolchain-cortex-m7.cmake) \
	  -DMIC_CONFIG_HEADER_TOOL=$(abspath $(BUILD_DIR))/arm/mic_config_header \
	  -DMIC_SCENARIO_FILE=$(abspath scenarios/$(SCENARIO).toml) >/dev/null
	cmake --build $(ARM_BUILD_DIR) -j $(JOBS)
	$(PY) -m firmware.arm.report --host-build $(abspath $(BUILD_DIR)) --arm-build $(abspath $(ARM_BUILD_DIR)) \
	  --scenario $(SCENARIO) --seconds $(ARM_SECONDS) --out runs/arm

# Fuzzing (libFuzzer + ASan + UBSan, clang-14; atheris for the LCM log reader): each target to
# FUZZ_RUNS executions, at most FUZZ_SECONDS each -> runs/fuzz/report.md. Outside `make test`
# (ctest's fuzz_replay.* run the committed corpus and crash reproducers there).
# The cap is what the slowest C++ target needs for 1e7 on a free core of a 2-core VM (fuzz_frames,
# ~4 700 s; firmware/fuzz/README.md), so `make fuzz` takes about 3-4 h there; the Python target
# stops at the cap (~1 000/s). FUZZ_SECONDS=900 gives a quick pass.
FUZZ_RUNS ?= 10000000
FUZZ_SECONDS ?= 6000
fuzz: setup  ## libFuzzer/atheris campaign, 1e7 runs per target (FUZZ_RUNS=, FUZZ_SECONDS= cap each) -> runs/fuzz/report.md
	$(PY) -m mic_sffr.fuzz.run --runs $(FUZZ_RUNS) --seconds $(FUZZ_SECONDS) --jobs $(JOBS)

# Bus faults (mic_sffr/experiments/faults.py): fig4_mdes_1 in lockstep under each fault (loss, bursts, reorder,
# duplicates, bit flips, injected by the nodes' FaultDriver) against the clean run -> runs/faults/report.md;
# the cases are campaigns/faults.toml (FAULT_SECONDS= overrides its run length)
faults: build-quiet  ## fig4_mdes_1 lockstep under each bus fault, a controller restart, each attack, vs the clean run -> runs/faults/report.md (FAULT_SECONDS=, FAULT_CASES=a,b, BUS=vcan0: in UML, FAULT_OUT=, FAULT_LOCKSTEP_TIMEOUT=s)
	MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) $(if $(filter vcan%,$(BUS)),bash tools/vcan/with-vcan.sh) \
	  $(PY) -m mic_sffr.experiments.faults $(if $(FAULT_SECONDS),--seconds $(FAULT_SECONDS)) $(if $(BUS),--bus $(BUS)) \
	  $(if $(FAULT_CASES),--only $(FAULT_CASES)) $(if $(FAULT_OUT),--out $(FAULT_OUT)) \
	  $(if $(FAULT_LOCKSTEP_TIMEOUT),--lockstep-timeout-s $(FAULT_LOCKSTEP_TIMEOUT))

faults-realtime: build-quiet  ## the attack cases in real time, judged by the deadline share vs the clean run -> runs/faults-realtime/report.md (FAULT_SECONDS=, FAULT_CASES=)
	MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) $(PY) -m mic_sffr.experiments.faults --realtime $(if $(FAULT_SECONDS),--seconds $(FAULT_SECONDS)) \
	  $(if $(FAULT_CASES),--only $(FAULT_CASES)) --out $(or $(FAULT_OUT),runs/faults-realtime)

# Campaigns (mic_sffr/experiments/campaign): sweeps and Monte Carlo over scenarios, each run a lockstep run in its
# own network namespace; local executor (one run per core) or Dask (DASK_SCHEDULER=tcp://host:8786,
# or CAMPAIGN_EXECUTOR=local:N for a LocalCluster) -> runs/campaigns/NAME/{results.csv,report.md}
CAMPAIGN ?= campaigns/mdes_sweep.toml
compare: build-quiet  ## MIC vs OIC, decentralized, J^T PD: campaigns/compare/ -> runs/compare/report.md (COMPARE_ONLY=figs,.. COMPARE_MC_RUNS=N)
	MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) $(PY) -m mic_sffr.experiments.compare \
	  $(if $(COMPARE_ONLY),--only $(COMPARE_ONLY)) $(if $(COMPARE_MC_RUNS),--mc-runs $(COMPARE_MC_RUNS))

robots: build-quiet  ## every robot of campaigns/robots.toml (the paper's first) over its own bus in lockstep -> runs/robots/report.md (ROBOTS_ONLY=a,b DURATION=)
	MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) $(PY) -m mic_sffr.experiments.robots_report \
	  $(if $(ROBOTS_ONLY),--only $(ROBOTS_ONLY)) $(if $(DURATION),--duration $(DURATION))

compare-runs: setup  ## two runs side by side: figures, truth distance by cycle, status bit-identity, overlay -> runs/compare-runs/A_vs_B (A=RUN_DIR B=RUN_DIR)
	@test -n "$(A)" -a -n "$(B)" || { echo "make compare-runs: give two run folders: A=runs/... B=runs/..."; exit 2; }
	$(PY) -m mic_sffr.analysis.compare_runs $(A) $(B)

mcap: setup  ## a run's telemetry as MCAP for Foxglove / PlotJuggler: RUN_DIR=runs/... -> RUN_DIR/telemetry.mcap (make run leaves one)
	@test -n "$(RUN_DIR)" || { echo "make mcap: RUN_DIR=runs/<run> is required" >&2; exit 2; }
	MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) $(PY) -m mic_sffr.report.telemetry_mcap $(RUN_DIR)

gallery: build-quiet  ## the README's figures, regenerated -> docs/gallery/ (a lockstep fig4_mdes_1_unsat run; make compare's laws figure when runs/compare has it)
	MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) $(PY) -m mic_sffr.experiments.gallery

campaign: build-quiet  ## sweep / Monte Carlo (CAMPAIGN=campaigns/NAME.toml, DASK_SCHEDULER=, CAMPAIGN_EXECUTOR=, CAMPAIGN_ONLY=0,3)
	MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) $(PY) -m mic_sffr.experiments.campaign $(CAMPAIGN) \
	  $(if $(CAMPAIGN_EXECUTOR),--executor $(CAMPAIGN_EXECUTOR)) $(if $(CAMPAIGN_ONLY),--only $(CAMPAIGN_ONLY))

campaign-cluster: build-quiet  ## the same campaign on a real Dask cluster: a scheduler and CLUSTER_WORKERS=2 worker processes in a private namespace (WORKER_REPO=another clone)
	MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) $(PY) -m mic_sffr.experiments.campaign.cluster $(CAMPAIGN) \
	  $(if $(CLUSTER_WORKERS),--workers $(CLUSTER_WORKERS)) $(if $(WORKER_REPO),--worker-repo $(WORKER_REPO))

# Soak (mic_sffr/bench/soak.py): SOAK_SECONDS of real time at 1 kHz with telemetry; pass = 0 messages lost
# (logger against both publishers), no RSS growth, no fd leak (each process, /proc every 10 s)
SOAK_SECONDS ?= 600
soak: build-quiet  ## 10 min real time: messages lost, RSS and fd growth per process -> runs/soak/soak.md (SOAK_SECONDS=)
	MIC_BUILD_DIR=$(abspath $(BUILD_DIR)) $(PY) -m mic_sffr.bench.soak --seconds $(SOAK_SECONDS) --scenario $(SCENARIO)

# Sanitizer builds (clang-14) in their own build dirs: ctest, then a 5 s lockstep closed loop.
# -O1 with line tables only: the usual sanitizer build, and about half the compile time of -O2 -g
# on the Eigen-heavy sources (a -O2 -g ASan TU took over 3 min here)
SAN_CMAKE = cmake -S . -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang-14 \
  -DCMAKE_CXX_COMPILER=clang++-14 -DPython3_EXECUTABLE=$(abspath $(PY)) \
  -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only -DNDEBUG" \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only -DNDEBUG" \
  -DMIC_PY_NATIVE_DIR=$(abspath $(BUILD_DIR))
# Python (the MJCF writer) loads the plain build's plugin: an instrumented one needs the sanitizer runtime
SAN_ENV = MIC_PY_NATIVE_DIR=$(abspath $(BUILD_DIR)) UBSAN_OPTIONS=suppressions=$(abspath tools/sanitizers/ubsan.supp):print_stacktrace=1:halt_on_error=1 \
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1
test-asan: build  ## ASan+UBSan build (build/asan): ctest + a 5 s lockstep loop
	@$(call cmake_home,build/asan)
	$(SAN_CMAKE) -B build/asan -DCMAKE_C_FLAGS="-fsanitize=address,undefined -fno-omit-frame-pointer" \
	  -DCMAKE_CXX_FLAGS="-fsanitize=address,undefined -fno-omit-frame-pointer" \
	  -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined" >/dev/null
	cmake --build build/asan -j $(JOBS)
	cd build/asan && $(SAN_ENV) ctest --output-on-failure -j $(JOBS)
	$(SAN_ENV) MIC_BUILD_DIR=$(abspath build/asan) $(PY) -m mic_sffr.stack.run_stack --scenario fig4_mdes_1 --mode lockstep \
	  --bus udp --duration 5 --no-plots --run-dir runs/sanitizers/asan-loop
test-tsan: build  ## TSan build (build/tsan): ctest + a 5 s lockstep loop (task, telemetry queue, status threads)
	@$(call cmake_home,build/tsan)
	$(SAN_CMAKE) -B build/tsan -DCMAKE_C_FLAGS="-fsanitize=thread" -DCMAKE_CXX_FLAGS="-fsanitize=thread" \
	  -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=thread" -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=thread" >/dev/null
	cmake --build build/tsan -j $(JOBS)
	cd build/tsan && $(SAN_ENV) ctest --output-on-failure -j $(JOBS)
	$(SAN_ENV) MIC_BUILD_DIR=$(abspath build/tsan) $(PY) -m mic_sffr.stack.run_stack --scenario fig4_mdes_1 --mode lockstep \
	  --bus udp --duration 5 --no-plots --run-dir runs/sanitizers/tsan-loop

clean:  ## remove build outputs (keeps .venv and runs/)
	rm -rf build
