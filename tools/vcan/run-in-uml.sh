#!/usr/bin/env bash
# Runs CMD inside user-mode Linux (Debian's `user-mode-linux`, a Linux 6.1 kernel that runs as an
# ordinary host process), where vcan0 exists as a real SocketCAN CAN FD interface, for hosts whose
# kernel has no CAN support.
#
#   tools/vcan/run-in-uml.sh [CMD ARG...]      (default CMD: ip -d link show vcan0)
#
# UML's root file system is the host's own (hostfs, read-write), so the repository, its .venv and
# the build outputs run as they are, and whatever CMD writes (a run folder under runs/, $VCAN_OUT)
# is on the host at once. Its init (written here, run by the host's bash) mounts /proc, /sys,
# /dev/shm, /dev/pts and /run, loads can, can-raw, can-dev, vcan and can-gw by path from
# /usr/lib/uml/modules/<ver>/kernel, creates vcan0 (CAN FD: mtu 72) and brings it and lo (with
# multicast and the 224.0.0.0/4 route, for LCM) up, then runs CMD as root in the current folder
# with the caller's environment, stdin /dev/null. CMD's stdout and stderr are streamed to this
# script's stdout and stderr while it runs; its exit code is this script's exit code.
#
# No network: UML gets no network device (no eth0= option), so nothing CMD sends can leave.
# UML is one virtual CPU: every process of CMD shares it.
#
# Ctrl-C (SIGINT/SIGTERM) here asks CMD to stop: its process group gets SIGINT inside UML (so
# run_stack writes its summary); a second Ctrl-C, or 30 s without an exit, kills UML.
#
# Environment:
#   VCAN_TIMEOUT=S     whole run, boot included, in seconds (default 600); exit 124 when exceeded.
#   VCAN_MEMORY=SIZE   UML memory (default 1G; backed by a deleted file in /dev/shm or $TMPDIR).
#   VCAN_UML=FILE      the UML kernel (default: linux.uml on PATH, from `user-mode-linux`).
#   VCAN_OUT=DIR       created if missing and exported to CMD (tests keep their results there).
#   VCAN_UML_LOG=FILE  keep UML's console (kernel messages) there (default: shown only on failure).
#   VCAN_UML_RT=PRIO   run UML (all its host processes) SCHED_FIFO at PRIO on the host (`chrt -f`),
#                      as the native stack's real-time nodes run; for timing runs (make bench, make
#                      run MODE=realtime). UML sleeps on the host when idle, and the host kernel's
#                      real-time throttling keeps 5 % of each second for everything else.
#
# Inside, CMD sees VCAN_UML=1 (besides the caller's environment) and can find the boot time
# (host launch to CMD start, seconds) in $VCAN_BOOT_S.
#
# Exit codes: CMD's; 77 when UML cannot run here (no linux.uml or no CAN modules; one stderr line
# "vcan-uml: skip: <reason>"); 124 timeout; 125 setting up vcan0 failed, or UML ended without
# reporting CMD's exit code (its console log is printed).
set -uo pipefail

skip() { echo "vcan-uml: skip: $*" >&2; exit 77; }
fail() { echo "vcan-uml: error: $*" >&2; exit 125; }

(($#)) || set -- ip -d link show vcan0
timeout_s=${VCAN_TIMEOUT:-600}
[[ $timeout_s =~ ^[0-9]+$ ]] || fail "VCAN_TIMEOUT=$timeout_s is not a whole number of seconds"
# Deadline in microseconds from now (bash's SECONDS counts whole seconds and fired up to 1 s early).
deadline_us=$(( ${EPOCHREALTIME/./} + timeout_s * 1000000 ))

# --- what UML needs on the host -------------------------------------------------------------
uml=${VCAN_UML:-$(command -v linux.uml)}
[ -n "$uml" ] || skip "linux.uml not found: install Debian's user-mode-linux (bash tools/vcan/setup.sh as root; tools/vcan/apt-packages.txt)"
[ -x "$uml" ] || skip "UML kernel $uml is not executable"
# the kernel's release names its module folder: the Debian package has exactly one
mods=
for d in /usr/lib/uml/modules/*/kernel; do [ -d "$d" ] && mods=$d; done
[ -n "$mods" ] || skip "no UML modules under /usr/lib/uml/modules/<ver>/kernel (user-mode-linux incomplete?)"
for m in net/can/can.ko net/can/can-raw.ko drivers/net/can/dev/can-dev.ko drivers/net/can/vcan.ko net/can/can-gw.ko; do
  [ -f "$mods/$m" ] || skip "UML module $mods/$m missing"
done

out=${VCAN_OUT:-}
if [ -n "$out" ]; then
  mkdir -p "$out" && out=$(cd "$out" && pwd) || fail "cannot create VCAN_OUT=$out"
  export VCAN_OUT=$out
fi

# The exchange folder: the host and UML share files, so it is just a host folder. Not under
# /dev/shm or /run, which UML mounts over.
work=$(mktemp -d "${TMPDIR:-/tmp}/vcan-uml.XXXXXX") || fail "cannot create a work folder"
uml_pid=
cleanup() {
  [ -n "$uml_pid" ] && kill -KILL -- "-$uml_pid" 2>/dev/null
  rm -rf "$work"
}
trap cleanup EXIT

# --- UML's init: the host's bash runs it as PID 1 inside UML --------------------------------
export -p | grep -vE '^declare -x (BASHOPTS|BASH_VERSINFO|EUID|PPID|SHELLOPTS|SHLVL|UID|PWD|OLDPWD|_)=' \
  > "$work/env" || true
{
  echo '#!/bin/bash'
  echo 'set -u'
  printf 'work=%q mods=%q cwd=%q t_launch=%q\n' "$work" "$mods" "$PWD" "$EPOCHREALTIME"
  cat <<'EOF'
exec </dev/null >"$work/init.log" 2>&1
export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
setup() {
  # few processes: each costs UML a host process set-up (0.1-0.5 s on a loaded host)
  mount -a -T "$work/fstab" || return 1            # /proc /sys /dev/shm /dev/pts /run
  read -r up0 _ < /proc/uptime
  # SocketCAN: can-dev before vcan (vcan uses its helpers); can-gw for cangw
  for m in net/can/can.ko net/can/can-raw.ko drivers/net/can/dev/can-dev.ko \
           drivers/net/can/vcan.ko net/can/can-gw.ko; do
    insmod "$mods/$m" || return 1
  done
  ip -batch "$work/ip.batch" || return 1           # vcan0 (CAN FD), lo with the LCM route
  # 4 MB socket receive buffers (the default 208 kB holds ~150 CAN FD frames): one CPU shared by
  # every process, so a reader (the Python bus logger) can be off the CPU for a burst of cycles
  echo 4194304 > /proc/sys/net/core/rmem_default && echo 4194304 > /proc/sys/net/core/rmem_max || return 1
}
stop() { sync; echo o > /proc/sysrq-trigger 2>/dev/null && sleep 5; halt -ff; }   # power off now (sysrq o), else reboot(2) via halt -ff
up0=?
if ! setup; then echo setup-failed > "$work/rc"; stop; fi
. "$work/env"
export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin:$PATH VCAN_UML=1
# no vDSO in UML: clock_gettime is a system call; MuJoCo 4 would read the clock ~30 times a step
export MIC_MJ_TIMERS=${MIC_MJ_TIMERS:-0}
# boot time without forking (every fork costs UML 0.1-0.5 s on a loaded host): host launch to
# now (EPOCHREALTIME: UML's clock is the host's), and kernel start to init / to here (uptime)
read -r up1 _ < /proc/uptime
now=$EPOCHREALTIME
b=$(( 10#${now/./} - 10#${t_launch/./} ))              # us
i=$(( 10#${up1/./}0000 - 10#${up0/./}0000 ))            # us (uptime has 2 decimals)
printf -v VCAN_BOOT_S '%d.%02d' $((b / 1000000)) $((b % 1000000 / 10000))
printf -v ibuf '%d.%02d' $((i / 1000000)) $((i % 1000000 / 10000))
export VCAN_BOOT_S
echo "$VCAN_BOOT_S (kernel to init $up0 s, init to CMD $ibuf s)" > "$work/boot_s"
cd "$cwd" || { echo setup-failed > "$work/rc"; stop; }
# CMD in its own session (a child of a non-interactive shell is no group leader, so setsid does
# not fork: $! is CMD), so that a stop request can SIGINT its whole process group
setsid "$@" >"$work/stdout" 2>"$work/stderr" &
pid=$!
# poll for the host's stop request without forking (no `sleep` process twice a second beside a
# timing run): read -t on a FIFO nobody writes is a builtin timed wait
mkfifo /run/vcan-idle && exec 3<>/run/vcan-idle
stopped=0
while kill -0 "$pid" 2>/dev/null; do      # bash reaps CMD on SIGCHLD: kill -0 then fails
  if ((!stopped)) && [ -e "$work/stop" ]; then kill -INT -- "-$pid" 2>/dev/null; stopped=1; fi
  read -r -t 0.5 -u 3 _ 2>/dev/null
done
wait "$pid"; echo $? > "$work/rc"
stop
EOF
} > "$work/init"
# CMD and its arguments, as a bash array the init takes as "$@"
{ printf 'set --'; printf ' %q' "$@"; echo; } > "$work/cmd"
sed -i '/^exec <\/dev\/null/a . "$work/cmd"' "$work/init"
chmod +x "$work/init"
cat > "$work/fstab" <<'EOF'
proc    /proc     proc   defaults 0 0
sysfs   /sys      sysfs  defaults 0 0
shm     /dev/shm  tmpfs  mode=1777,X-mount.mkdir 0 0
devpts  /dev/pts  devpts X-mount.mkdir 0 0
run     /run      tmpfs  mode=755 0 0
EOF
cat > "$work/ip.batch" <<'EOF'
link add dev vcan0 type vcan
link set vcan0 mtu 72
link set vcan0 up
link set lo up
link set lo multicast on
route add 224.0.0.0/4 dev lo
EOF
: > "$work/stdout"; : > "$work/stderr"

rt=()
if [ -n "${VCAN_UML_RT:-}" ]; then
  [[ $VCAN_UML_RT =~ ^[0-9]+$ ]] && ((VCAN_UML_RT >= 1 && VCAN_UML_RT <= 99)) ||
    fail "VCAN_UML_RT=$VCAN_UML_RT is not a SCHED_FIFO priority (1-99)"
  chrt -f "$VCAN_UML_RT" true 2>/dev/null || fail "VCAN_UML_RT=$VCAN_UML_RT: chrt -f not permitted here (root or CAP_SYS_NICE)"
  rt=(chrt -f "$VCAN_UML_RT")
fi

# --- boot -------------------------------------------------------------------------------------
t0=$(date +%s.%N)
# setsid: UML and the host processes it forks for its own processes form one process group,
# killed as a whole on timeout or exit; its console (kernel messages) goes to uml.log.
setsid "${rt[@]}" "$uml" mem="${VCAN_MEMORY:-1G}" root=/dev/root rootfstype=hostfs rw init="$work/init" \
  quiet con=null con0=null,fd:1 </dev/null >"$work/uml.log" 2>&1 &
uml_pid=$!
tail -q -s 0.1 -n +1 --pid="$uml_pid" -F "$work/stdout" 2>/dev/null &
t_out=$!
tail -q -s 0.1 -n +1 --pid="$uml_pid" -F "$work/stderr" >&2 2>/dev/null &
t_err=$!

stopping=0
on_signal() {
  if ((stopping)); then echo "vcan-uml: second interrupt: killing UML" >&2; kill -KILL -- "-$uml_pid" 2>/dev/null
  else stopping=$SECONDS; touch "$work/stop"; echo "vcan-uml: interrupt: asking CMD to stop (again: kill)" >&2; fi
}
trap on_signal INT TERM
timed_out=0
while kill -0 "$uml_pid" 2>/dev/null; do
  if (( ${EPOCHREALTIME/./} >= deadline_us )); then
    timed_out=1; kill -KILL -- "-$uml_pid" 2>/dev/null; break
  fi
  if ((stopping && SECONDS - stopping > 30)); then
    echo "vcan-uml: CMD did not stop within 30 s: killing UML" >&2; kill -KILL -- "-$uml_pid" 2>/dev/null
  fi
  sleep 0.2 & wait $! 2>/dev/null
done
wait "$uml_pid" 2>/dev/null
wait "$t_out" "$t_err" 2>/dev/null
uml_pid=
t1=$(date +%s.%N)
[ -n "${VCAN_UML_LOG:-}" ] && cp "$work/uml.log" "$VCAN_UML_LOG"
printf 'vcan-uml: UML %s, boot %s s, %.1f s wall\n' "$(basename "$(dirname "$mods")")" \
  "$(cat "$work/boot_s" 2>/dev/null || echo '?')" "$(awk "BEGIN{print $t1 - $t0}")" >&2

if ((timed_out)); then
  echo "vcan-uml: error: timeout after ${timeout_s} s (VCAN_TIMEOUT)" >&2; exit 124
fi
if [ ! -f "$work/rc" ]; then
  echo "vcan-uml: error: UML ended without CMD's exit code; its console and init log:" >&2
  tail -n 30 "$work/uml.log" "$work/init.log" >&2
  exit 125
fi
rc=$(cat "$work/rc")
if [ "$rc" = setup-failed ]; then
  echo "vcan-uml: error: setting up UML (mounts, CAN modules, vcan0) failed:" >&2
  cat "$work/init.log" >&2
  exit 125
fi
exit "$rc"
