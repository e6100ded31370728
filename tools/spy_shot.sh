#!/usr/bin/env bash
# `make spy-shot`: a screenshot of lcm-spy decoding a running system.
# lcm-spy (tools/spy.sh) on an Xvfb display, inside the network namespace of the running stack
# when there is one (tools/join-stack: the newest `make run`), else of a lockstep run of the
# stack it starts itself (mic_sffr/stack/run_stack.py, runs/spy-shot); after SPY_WAIT_S seconds of
# traffic the screen is grabbed (Pillow's X grab; with xdotool the status channel's decoded view
# is opened first) into OUT (default runs/spy-shot/lcm-spy.png; `OUT=docs/lcm-spy.png` renews
# the README's). Everything it started is stopped by PID.
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
cd "$top"
if [ "${MIC_NETNS:-}" != 1 ]; then
  if tools/join-stack true 2>/dev/null; then      # a stack is running: shoot it
    exec tools/join-stack env SPY_SHOT_OWN_STACK=0 MIC_NETNS=1 bash "$0" "$@"
  fi
  exec tools/netns-run bash "$0" "$@"
fi
own=${SPY_SHOT_OWN_STACK:-1}
run_dir=runs/spy-shot
mkdir -p "$run_dir"
out=${OUT:-$run_dir/lcm-spy.png}
wait_s=${SPY_WAIT_S:-12}
py=.venv/bin/python
command -v Xvfb >/dev/null || { echo "spy-shot: Xvfb not installed (Debian package xvfb)" >&2; exit 1; }
disp=":$(( 90 + RANDOM % 9 ))"
Xvfb "$disp" -screen 0 1400x900x24 -nolisten tcp >/dev/null 2>&1 &
xvfb=$!
stack=
if [ "$own" = 1 ]; then
  "$py" -m mic_sffr.stack.run_stack --scenario "${SCENARIO:-fig4_mdes_1}" --mode lockstep --duration 30 \
    --run-dir "$run_dir/run" --no-plots > /dev/null 2>&1 &
  stack=$!
  # wait (60 s at most) until the controller reports its first status line: the loop is running
  for _ in $(seq 600); do
    grep -q "^status" "$run_dir/run/controller.log" 2>/dev/null && break
    kill -0 "$stack" 2>/dev/null || { echo "spy-shot: the stack stopped early (see $run_dir/run)" >&2; exit 1; }
    sleep 0.1
  done
else
  echo "spy-shot: shooting the running stack"
fi
DISPLAY=$disp MIC_NETNS=1 bash tools/spy.sh > "$run_dir/spy.log" 2>&1 &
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
if [ -n "$stack" ]; then
  kill -INT "$stack" 2>/dev/null || true
  wait "$stack" 2>/dev/null || true
fi
kill "$xvfb" 2>/dev/null || true
[ $rc = 0 ] && echo "spy-shot: $out" || echo "spy-shot: screen grab failed (see $run_dir/spy.log)" >&2
exit $rc
