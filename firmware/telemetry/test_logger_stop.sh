#!/usr/bin/env bash
# test_logger_stop.sh LOGGER (ctest telemetry_logger_stops_on_signal, inside tools/netns-run):
# the property: mic_lcm_logger stopped by SIGINT or SIGTERM while it waits for messages (the way
# mic_sffr/stack/run_stack.py stops it) exits 0 with its log file written. A stop signal is the normal end,
# not "LCM receive failed": under ThreadSanitizer the handler runs after the interrupted wait has
# returned, and the logger exited 1 on every stop (make test-tsan, 2026-12-17).
set -u
logger=${1:?usage: test_logger_stop.sh MIC_LCM_LOGGER}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail=0
for sig in INT TERM; do
  "$logger" -f -l 'udpm://239.255.76.67:7667?ttl=0' "$tmp/$sig.lcmlog" 2>"$tmp/$sig.err" &
  pid=$!
  for _ in $(seq 200); do grep -q 'listening' "$tmp/$sig.err" && break; sleep 0.05; done
  sleep 0.5   # well inside its 100 ms waits
  kill -"$sig" "$pid"
  wait "$pid"
  rc=$?
  if [ "$rc" -ne 0 ]; then
    echo "FAIL: SIG$sig: mic_lcm_logger exited $rc: $(tr '\n' ' ' < "$tmp/$sig.err")"
    fail=1
  elif [ ! -f "$tmp/$sig.lcmlog" ]; then
    echo "FAIL: SIG$sig: exit 0 but no log file $tmp/$sig.lcmlog"
    fail=1
  else
    echo "ok: SIG$sig: exit 0, log written"
  fi
done
exit "$fail"
