#!/usr/bin/env bash
# Runs systemd-analyze verify on the generated unit, with ExecStart pointed
# at the binary under test (the installed path does not exist in a build tree).
set -euo pipefail
unit=$1
binary=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
sed -E "s|^ExecStart=[^ ]+|ExecStart=$binary|" "$unit" >"$work/usard.service"
out=$(systemd-analyze verify "$work/usard.service" 2>&1) || { echo "$out"; exit 1; }
# verify prints warnings without failing; any line about our unit is a defect.
if grep -F "usard.service" <<<"$out"; then
  echo "systemd-analyze verify complained about the unit" >&2
  exit 1
fi
echo "systemd-analyze verify: usard.service OK"
