#!/usr/bin/env bash
# Installs the Debian packages listed in tools/debian-packages.txt that are
# missing. Idempotent: when everything is present it installs nothing and does
# not touch the network.
set -euo pipefail

usard_install_deps() {
  local root list missing=()
  root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
  list="$root/tools/debian-packages.txt"
  while read -r pkg; do
    pkg=${pkg%%#*}
    pkg=${pkg//[[:space:]]/}
    [[ -z "$pkg" ]] && continue
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q '^install ok installed$'; then
      missing+=("$pkg")
    fi
  done <"$list"

  if ((${#missing[@]} == 0)); then
    echo "usard: all $(grep -cvE '^\s*(#|$)' "$list") Debian packages are installed"
    return 0
  fi
  echo "usard: installing ${#missing[@]} missing Debian packages: ${missing[*]}"
  local sudo=()
  if ((EUID != 0)); then
    command -v sudo >/dev/null || { echo "usard: need root (or sudo) to install packages" >&2; return 1; }
    sudo=(sudo)
  fi
  export DEBIAN_FRONTEND=noninteractive
  "${sudo[@]}" apt-get update -qq
  "${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
}
