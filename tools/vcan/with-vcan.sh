#!/usr/bin/env bash
# with-vcan.sh CMD [ARG...]: runs CMD where SocketCAN vcan works. On a host whose kernel has vcan
# (vcan0 exists here, or a private network namespace can create one) CMD runs here as it is;
# otherwise inside user-mode Linux (tools/vcan/run-in-uml.sh: the host's files, a vcan0 of its
# own, no network device). `make run BUS=vcan0` and `make bench`'s vcan section go through it.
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
bash "$here/run-in-uml.sh" "$@"
rc=$?
if ((rc == 77)); then
  echo "with-vcan: this kernel has no vcan and user-mode Linux cannot run here (reason above):" \
       "install it (bash tools/vcan/setup.sh as root) or use BUS=udp" >&2
  exit 2
fi
exit "$rc"
