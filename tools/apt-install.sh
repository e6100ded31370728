#!/usr/bin/env bash
# apt-install.sh LIST...: installs the Debian packages named in the package-list files LIST (one
# name a line, # comments) that are not installed yet. Root: apt-get update once, then install.
# Not root and something is missing: names what is missing, exits 1. Idempotent.
set -euo pipefail
missing=()
for list in "$@"; do
  while read -r p; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done < <(grep -vE '^\s*(#|$)' "$list")
done
((${#missing[@]} == 0)) && exit 0
if [ "$(id -u)" != 0 ]; then
  echo "apt-install: missing Debian packages (run as root, or install them): ${missing[*]}" >&2
  exit 1
fi
echo "apt-install: installing Debian packages: ${missing[*]}"
apt-get -o DPkg::Lock::Timeout=900 update -qq
DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=900 install -y -qq --no-install-recommends "${missing[@]}"
