#!/usr/bin/env bash
# Runs inside the vcan guest after guest_smoke.sh, in the same boot (tests/vcan/test_vcan_guest.py):
# a short lockstep closed loop over real SocketCAN vcan0 - mic_sffr/stack/run_stack.py with the real
# controller (build/firmware/app/mic_controller) and plant node (build/firmware/plant/mic_plant) - with
# the traffic captured independently by `candump -L vcan0`. Records only; the host checks.
#
# The loop runs in the guest's root namespace (MIC_NETNS=1: tools/netns-run then runs it as it
# is), where the harness made vcan0 and where candump listens; a private namespace would get its
# own vcan0 that candump here cannot see. LCM multicast needs the 224.0.0.0/4 route on lo: the
# guest has no network device besides lo and vcan0, so nothing can leave it.
# Files in $VCAN_OUT:
#   loop/                  run_stack's run dir (bus.log, controller.log, plant.log, run.json, ...)
#   loop_candump.log       candump -L vcan0 during the run (leading warm-up frames ID 7EF)
#   loop_stack.txt         run_stack's output, each line prefixed with the guest's $EPOCHREALTIME
#   loop_times.txt         "key value" lines: duration_s, t_launch, t_end (guest CLOCK_REALTIME)
#   netns.txt              run_stack._has_interface('vcan0') in the root and in a fresh namespace
#   steps.txt              appended: loop_route, netns, loop_candump_warmup, loop, loop_candump
# Environment: VCAN_OUT (required), LOOP_DURATION_S (default 0.03: ~1 lockstep cycle per second
# under emulation), LOOP_TIMEOUT_S (default 420).
set -u
: "${VCAN_OUT:?set by tools/vcan/run-in-guest.sh}"
py=${PYTHON:-$PWD/.venv/bin/python}
dur=${LOOP_DURATION_S:-0.03}
step() { echo "$1 $2" >> "$VCAN_OUT/steps.txt"; echo "guest_loop: $1 rc=$2"; }
tmp=$(mktemp -d)

{ ip link set lo up && ip link set lo multicast on &&
  { ip route show 224.0.0.0/4 dev lo | grep -q . || ip route add 224.0.0.0/4 dev lo; }; } 2>&1
step loop_route $?

# run_stack decides in its own namespace whether vcan0 exists (sysfs would show the parent's)
{ echo "root $("$py" -c 'from mic_sffr.stack import run_stack; print(run_stack._has_interface("vcan0"))')"
  echo "netns $(unshare -n "$py" -c 'from mic_sffr.stack import run_stack; print(run_stack._has_interface("vcan0"))')"
} > "$VCAN_OUT/netns.txt" 2>&1
step netns $?

stdbuf -oL candump -L vcan0 > "$VCAN_OUT/loop_candump.log" 2> "$tmp/candump.err" &
dump=$!
warm=0
until grep -q ' 7EF#' "$VCAN_OUT/loop_candump.log" 2>/dev/null; do
  warm=$((warm + 1)); ((warm > 60)) && break
  cansend vcan0 7EF#00; sleep 0.5
done
((warm <= 60)); step loop_candump_warmup $?

echo "duration_s $dur" > "$VCAN_OUT/loop_times.txt"
echo "t_launch $EPOCHREALTIME" >> "$VCAN_OUT/loop_times.txt"
MIC_NETNS=1 MIC_PLANT_READY_TIMEOUT_S=300 timeout -k 20 -s INT "${LOOP_TIMEOUT_S:-420}" \
  "$py" -m mic_sffr.stack.run_stack --scenario fig4_mdes_1 --mode lockstep --bus vcan0 --duration "$dur" \
  --run-dir "$VCAN_OUT/loop" --no-plots --lockstep-timeout-s 60 2>&1 |
  while IFS= read -r line; do echo "$EPOCHREALTIME $line"; done > "$VCAN_OUT/loop_stack.txt"
rc=${PIPESTATUS[0]}
echo "t_end $EPOCHREALTIME" >> "$VCAN_OUT/loop_times.txt"
step loop "$rc"

# candump has every frame once it holds as many run frames as the bus logger wrote (bounded)
want=$(grep -c . "$VCAN_OUT/loop/bus.log" 2>/dev/null || echo 0)
for _ in $(seq 1 40); do
  (($(grep -vc ' 7EF#' "$VCAN_OUT/loop_candump.log") >= want)) && break; sleep 0.25
done
kill -INT "$dump"; wait "$dump"; step loop_candump $?
cat "$tmp/candump.err" >&2
rm -rf "$tmp"
exit 0
