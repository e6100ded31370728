#!/usr/bin/env bash
# Installs everything `make` needs on a fresh Debian 12 machine:
#  1. the Debian packages of tools/apt-packages.txt, firmware/arm/apt-packages.txt,
#     tools/fuzz/apt-packages.txt and tools/vcan/apt-packages.txt (apt-get, root);
#  2. a virtual environment .venv with the pinned packages of requirements.txt, and the project
#     itself installed editable (pyproject.toml: mic_sffr, tools), so no module edits sys.path.
# Idempotent: does nothing that is already done. Called by `make setup`.
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
cd "$top"

bash tools/apt-install.sh tools/apt-packages.txt
# The Cortex-M cross toolchain and QEMU of make firmware-arm (and its tests in make test).
bash tools/apt-install.sh firmware/arm/apt-packages.txt
# clang + libFuzzer/sanitizer runtimes: `make fuzz`, `make test-asan`, `make test-tsan` and the
# fuzz smoke of `make test` (without them, not root, that smoke skips and says why).
bash tools/apt-install.sh tools/fuzz/apt-packages.txt ||
  echo "bootstrap: clang-14 / libclang-rt-14-dev missing: the fuzz smoke will skip" >&2
# The real-vcan tier's packages (user-mode Linux with its CAN modules), so `make test` runs
# tests/vcan; optional: without them (not root, or VCAN_SKIP=1) tests/vcan skips and says why.
# (The QEMU guest's larger set is tools/vcan/qemu-apt-packages.txt: `make test-vcan-qemu`.)
if [ "${VCAN_SKIP:-}" != 1 ]; then
  bash tools/apt-install.sh tools/vcan/apt-packages.txt ||
    echo "bootstrap: real-vcan harness packages missing: tests/vcan will skip" >&2
fi

py=${PYTHON:-python3}
stamp=.venv/.requirements.sha256
# the stamp covers both files and this checkout's path (the editable install points at it)
want=$( { cat requirements.txt pyproject.toml; pwd; } | sha256sum | cut -d' ' -f1)
if [ ! -x .venv/bin/python ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "bootstrap: creating .venv from requirements.txt with $($py --version)"
  "$py" -m venv .venv
  .venv/bin/pip install -q --upgrade pip
  .venv/bin/pip install -q -r requirements.txt
  # setuptools is pinned in requirements.txt, hence no build isolation (nothing unpinned fetched)
  .venv/bin/pip install -q --no-build-isolation --no-deps -e . 2>&1 | grep -v -e BuildBackendWarning \
    -e '^ *!!' -e '^ *\*\*\*' -e 'Please be careful' -e 'name as your package' -e '^ *$' || true
  .venv/bin/python -c 'import mic_sffr.scenario.scenario, mic_sffr.stack.stack' || { echo "bootstrap: editable install of the project failed" >&2; exit 1; }
  echo "$want" > "$stamp"
fi
