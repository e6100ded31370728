#!/usr/bin/env bash
# `make spy-shot`: a screenshot of lcm-spy decoding a running system, for the README.
# Inside one private network namespace: Xvfb, a lockstep run of the stack (tools/run_stack.py),
# lcm-spy (tools/spy.sh) on the Xvfb display; after SPY_WAIT_S seconds of traffic the screen is
# grabbed (Pillow's X grab; with xdotool the status channel's decoded view is opened first) into OUT (default docs/lcm-spy.png). Everything is stopped by PID.
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
cd "$top"
if [ "${MIC_NETNS:-}" != 1 ]; then exec tools/netns-run bash "$0" "$@"; fi
out=${OUT:-docs/lcm-spy.png}
wait_s=${SPY_WAIT_S:-12}
py=.venv/bin/python
command -v Xvfb >/dev/null || { echo "spy-shot: Xvfb not installed (Debian package xvfb)" >&2; exit 1; }
disp=":$(( 90 + RANDOM % 9 ))"
Xvfb "$disp" -screen 0 1400x900x24 -nolisten tcp >/dev/null 2>&1 &
xvfb=$!
run_dir=runs/spy-shot
"$py" -m tools.run_stack --scenario "${SCENARIO:-fig4_mdes_1}" --mode lockstep --duration 30 \
  --run-dir "$run_dir" --no-plots > /dev/null 2>&1 &
stack=$!
# wait (60 s at most) until the controller reports its first status line: the loop is running
for _ in $(seq 600); do
  grep -q "^status" "$run_dir/controller.log" 2>/dev/null && break
  kill -0 "$stack" 2>/dev/null || { echo "spy-shot: the stack stopped early (see $run_dir)" >&2; exit 1; }
  sleep 0.1
done
DISPLAY=$disp bash tools/spy.sh > "$run_dir/spy.log" 2>&1 &
spy=$!
sleep "$wait_s"
# open the controller-status channel's decoded view (double-click its row), when xdotool exists
if command -v xdotool >/dev/null; then
  DISPLAY=$disp xdotool mousemove 80 27 click --repeat 2 --delay 120 1 || true
  sleep 3
fi
rc=0
DISPLAY=$disp "$py" -c "from PIL import ImageGrab; ImageGrab.grab(xdisplay='$disp').save('$out')" || rc=1
kill "$spy" 2>/dev/null || true
kill -INT "$stack" 2>/dev/null || true
wait "$stack" 2>/dev/null || true
kill "$xvfb" 2>/dev/null || true
[ $rc = 0 ] && echo "spy-shot: $out" || echo "spy-shot: screen grab failed (see $run_dir/spy.log)" >&2
exit $rc
