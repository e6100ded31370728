#!/usr/bin/env bash
# setup.sh [uml|qemu]: installs the Debian packages of a real-vcan harness when root:
#   uml  (default) tools/vcan/apt-packages.txt: user-mode-linux, can-utils, iproute2, kmod,
#        rt-tests (tools/bootstrap.sh installs these too);
#   qemu tools/vcan/qemu-apt-packages.txt: QEMU, Debian's stock kernel with its modules, busybox
#        (about 450 MB; virtme-ng itself is in requirements.txt, .venv).
# Idempotent: installs only what is missing. Not root and something missing: says what, exits 1
# (the harness then skips with exit 77).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
case ${1:-uml} in
  uml) list=$here/apt-packages.txt ;;
  qemu) list=$here/qemu-apt-packages.txt ;;
  *) echo "usage: setup.sh [uml|qemu]" >&2; exit 2 ;;
esac
if bash "$here/../apt-install.sh" "$list"; then
  echo "vcan setup (${1:-uml}): Debian packages present"
else
  exit 1
fi
