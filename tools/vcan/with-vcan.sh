#!/usr/bin/env bash
# with-vcan.sh CMD [ARG...]: runs CMD where SocketCAN vcan works. On a host whose kernel has vcan
# (vcan0 exists here, or a private network namespace can create one) CMD runs here as it is;
# otherwise inside user-mode Linux (tools/vcan/run-in-uml.sh: the host's files, a vcan0 of its
# own, no network device). `make run BUS=vcan0` and `make bench`'s vcan section go through it.
# A mic_sffr/stack/run_stack.py CMD runs in UML with --no-plots; its plots are then made here, on the host.
#
# Environment: VCAN_WHERE=auto|host|uml (default auto: the test above), VCAN_TIMEOUT (default
# here 86400 s: CMD's own duration bounds it), and the other VCAN_* of run-in-uml.sh.
# Exit codes: CMD's; 2 when vcan is possible nowhere (one line saying why); run-in-uml.sh's 124
# (timeout) and 125 (UML set-up failed).
set -uo pipefail
here=$(cd "$(dirname "$0")" && pwd)
(($#)) || { echo "usage: with-vcan.sh CMD [ARG...]" >&2; exit 2; }

host_has_vcan() {
  [ -e /sys/class/net/vcan0 ] && return 0
  # the kernel can make one (vcan built in or loadable): try in a throw-away namespace
  local u=(-n); [ "$(id -u)" = 0 ] || u=(-r -n)
  unshare "${u[@]}" ip link add dev vcan0 type vcan 2>/dev/null
}

where=${VCAN_WHERE:-auto}
case $where in
  auto) if host_has_vcan; then where=host; else where=uml; fi ;;
  host|uml) ;;
  *) echo "with-vcan: VCAN_WHERE=$where: expected auto, host or uml" >&2; exit 2 ;;
esac
[ "$where" = host ] && exec "$@"

export VCAN_TIMEOUT=${VCAN_TIMEOUT:-86400}
# UML is a host process: hold the host's PM QoS request for zero idle exit latency while it runs
# (firmware/bus/include/mic/rt/cpu_latency.hpp: what the nodes do on the host, and what cyclictest
# does). The request lasts while fd 9 is open; a 32-bit 0 in binary.
if [ -w /dev/cpu_dma_latency ] && exec 9>/dev/cpu_dma_latency 2>/dev/null; then
  printf '\0\0\0\0' >&9 || echo "with-vcan: note: cpu_dma_latency request failed" >&2
fi
# mic_sffr/stack/run_stack.py's plots (matplotlib) take minutes inside UML and seconds on the host: run the
# stack with --no-plots in UML, then mic_sffr/report/plot_run.py here on the run folder it reports
plots=0 py=
for ((k = 1; k <= $#; k++)); do
  [[ ${!k} == */run_stack.py || ${!k} == run_stack.py ]] && { plots=1; ((k > 1)) && { j=$((k - 1)); py=${!j}; }; }
  [[ ${!k} == --no-plots ]] && { plots=0; break; }
done
log=
if ((plots)); then
  set -- "$@" --no-plots
  log=$(mktemp "${TMPDIR:-/tmp}/with-vcan.XXXXXX")
  trap 'rm -f "$log"' EXIT
  bash "$here/run-in-uml.sh" "$@" | tee -i "$log"   # -i: Ctrl-C must reach run-in-uml.sh, not end the pipe
  rc=${PIPESTATUS[0]}
else
  bash "$here/run-in-uml.sh" "$@"
  rc=$?
fi
if ((rc == 77)); then
  echo "with-vcan: this kernel has no vcan and user-mode Linux cannot run here (reason above):" \
       "install it (bash tools/vcan/setup.sh as root) or use BUS=udp" >&2
  exit 2
fi
if ((plots)) && [ -n "$log" ]; then
  dir=$(sed -n 's/^run_stack: outputs in \(.*\):$/\1/p' "$log" | tail -n 1)
  if [ -n "$dir" ] && [ -f "$dir/telemetry.lcmlog" ] && ! grep -q '"interrupted": true' "$dir/run.json" 2>/dev/null; then
    top=$(cd "$here/../.." && pwd)
    if "${py:-python3}" -m mic_sffr.report.plot_run "$dir" > "$dir/plot.log" 2>&1; then
      echo "with-vcan: plots made on the host: $(sed -n 's/^wrote //p' "$dir/plot.log" | xargs -n1 basename | tr '\n' ' ')"
    else
      echo "with-vcan: mic_sffr/report/plot_run.py failed, see $dir/plot.log" >&2
    fi
  fi
fi
exit "$rc"
