#!/usr/bin/env bash
# Installs the build tree into a scratch DESTDIR and checks the FHS layout.
set -euo pipefail
build=$1
dest=$(mktemp -d)
trap 'rm -rf "$dest"' EXIT
prefix=$(sed -n "s/^CMAKE_INSTALL_PREFIX:PATH=//p" "$build/CMakeCache.txt")
DESTDIR=$dest cmake --install "$build" >/dev/null
bin=${prefix#/}/bin
status=0
for f in $bin/usard $bin/usarctl $bin/usar-sim $bin/usar-slam $bin/usar-eval etc/usard/sim.yaml etc/usard/scenarios/office-loop.yaml etc/usard/robot.yaml etc/usard/bench.yaml etc/usard/robot-description.yaml \
         etc/usard/usard.yaml lib/systemd/system/usard.service lib/udev/rules.d/60-usard.rules \
         usr/lib/sysusers.d/usard.conf; do
  if [[ -e "$dest/$f" ]]; then echo "ok      /$f"; else echo "MISSING /$f"; status=1; fi
done
grep -q "^ExecStart=$prefix/bin/usard --config /etc/usard/usard.yaml" "$dest/lib/systemd/system/usard.service" ||
  { echo "ExecStart does not point at the installed binary and config"; status=1; }
"$dest/$bin/usard" --check-config "$dest/etc/usard/usard.yaml" || status=1
"$dest/$bin/usard" --check-config "$dest/etc/usard/sim.yaml" || status=1
exit $status
