#!/usr/bin/env bash
# usar-slam and usar-eval as a user runs them: a real CARMEN snippet in, a
# trajectory, maps and a timing summary out; the evaluator's numbers on a
# trajectory against itself and its distinct exits on bad input.
set -euo pipefail
slam=$1 eval=$2 data=$3
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

"$slam" --carmen "$data/carmen/raw-snippet.clf" --out "$out/run" >"$out/log" 2>&1
for f in trajectory.txt map.pgm map.yaml map.png map.tif timing.json; do
  [[ -s $out/run/$f ]] || { echo "missing $f"; cat "$out/log"; exit 1; }
done
[[ $(grep -vc '^#' "$out/run/trajectory.txt") == 3 ]] || { echo "expected 3 poses"; exit 1; }
head -c 2 "$out/run/map.pgm" | grep -q P5 || { echo "map.pgm is not a PGM"; exit 1; }

"$eval" slam --estimate "$out/run/trajectory.txt" --reference "$out/run/trajectory.txt" >"$out/self"
grep -q 'ATE       RMSE 0.0000 m' "$out/self" || { cat "$out/self"; exit 1; }
grep -q 'RPE K=1 .* 2 pairs  translation 0.0000' "$out/self" || { cat "$out/self"; exit 1; }

# Times that cannot pair poses (all 0, as some public logs have them):
# paired by index, and said so.
awk '/^#/ {print; next} {$1 = "0.000000"; print}' "$out/run/trajectory.txt" >"$out/zero.txt"
"$eval" slam --estimate "$out/zero.txt" --reference "$out/zero.txt" >"$out/zself" 2>"$out/zerr"
grep -q 'paired by index' "$out/zerr" || { cat "$out/zerr"; exit 1; }
grep -q 'ATE       RMSE 0.0000 m' "$out/zself" || { cat "$out/zself"; exit 1; }

# The suite on a one-log suite made of the snippet: each run in a process of
# its own, its peak RSS and map memory printed.
mkdir -p "$out/suite"
gzip -c "$data/carmen/raw-snippet.clf" >"$out/suite/snippet-seed1.log.gz"
cp "$out/run/trajectory.txt" "$out/suite/snippet.ref.txt"
"$eval" slam --carmen-suite "$out/suite" --logs snippet --seeds 1 >"$out/suiteout" 2>&1 || { cat "$out/suiteout"; exit 1; }
grep -Eq 'snippet +seed 1 +peak RSS +[0-9.]+ MB +map +[0-9.]+ MB' "$out/suiteout" || { cat "$out/suiteout"; exit 1; }
# With loop closure: the closures rejected per reason, and each one in a file.
"$eval" slam --carmen-suite "$out/suite" --logs snippet --seeds 1 --loop-closure --out "$out/lc" >"$out/lcout" 2>&1 ||
  { cat "$out/lcout"; exit 1; }
grep -Eq 'snippet +seed 1 +accepted +[0-9]+ +rejected: ambiguous +[0-9]+ +poor refinement +[0-9]+ +inconsistent +[0-9]+' \
  "$out/lcout" || { cat "$out/lcout"; exit 1; }
grep -Eq 'snippet +seed 1 .* graph +[0-9.]+ MB' "$out/lcout" || { cat "$out/lcout"; exit 1; }
head -1 "$out/lc/snippet-seed1/rejected-closures.txt" | grep -q '^# scan submap_first_scan reason' ||
  { echo "no rejected-closures.txt"; exit 1; }
"$slam" --carmen "$data/carmen/raw-snippet.clf" --out "$out/lcrun" --loop-closure \
  --rejected-closures "$out/rejected.txt" >"$out/lclog" 2>&1 || { cat "$out/lclog"; exit 1; }
head -1 "$out/rejected.txt" | grep -q '^# scan submap_first_scan reason' || { cat "$out/lclog"; exit 1; }

# Localisation only on the map just saved: the map is not changed and the
# timing summary says where the scans were.
"$slam" --carmen "$data/carmen/raw-snippet.clf" --out "$out/loc" --map "$out/run/map.yaml" >"$out/loclog" 2>&1 ||
  { cat "$out/loclog"; exit 1; }
grep -q 'localisation: .* scans tracking' "$out/loclog" || { cat "$out/loclog"; exit 1; }
grep -q '"fixed_map": true' "$out/loc/timing.json" || { cat "$out/loc/timing.json"; exit 1; }
# The same occupied (0) and free (254) pixels; the unknown margin may differ.
count() { LC_ALL=C tr -cd "$1" <"$2" | wc -c; }
for v in '\000' '\376'; do
  [[ $(count "$v" "$out/run/map.pgm") == $(count "$v" "$out/loc/map.pgm") ]] ||
    { echo "localisation changed the map"; exit 1; }
done
[[ $(count '\000' "$out/run/map.pgm") -gt 100 ]] || { echo "the map has no walls"; exit 1; }
# A map that is not there: exit 66; a corrupt one: exit 65.
rc=0
"$slam" --carmen "$data/carmen/raw-snippet.clf" --out "$out/loc2" --map "$out/nomap.yaml" 2>/dev/null || rc=$?
[[ $rc == 66 ]] || { echo "missing map: exit $rc"; exit 1; }
printf 'image: map.pgm\nresolution: banana\n' >"$out/run/bad.yaml"
rc=0
"$slam" --carmen "$data/carmen/raw-snippet.clf" --out "$out/loc3" --map "$out/run/bad.yaml" 2>"$out/maperr" || rc=$?
[[ $rc == 65 ]] || { echo "corrupt map: exit $rc"; cat "$out/maperr"; exit 1; }

# A malformed line: exit 65 and the line number; a missing file: exit 66.
printf 'ODOM 1 2 3 0 0 0 1 h 1\nFLASER 3 1 2\nODOM 1 2 3 0 0 0 2 h 2\n' >"$out/bad.log"
rc=0
"$slam" --carmen "$out/bad.log" --out "$out/bad" 2>"$out/err" || rc=$?
[[ $rc == 65 ]] || { echo "malformed log: exit $rc"; exit 1; }
grep -q 'bad.log:2:' "$out/err" || { cat "$out/err"; exit 1; }
rc=0
"$slam" --carmen "$out/none.log" --out "$out/none" 2>/dev/null || rc=$?
[[ $rc == 66 ]] || { echo "missing log: exit $rc"; exit 1; }
rc=0
"$eval" slam --estimate "$out/run/trajectory.txt" --reference "$out/bad.log" 2>/dev/null || rc=$?
[[ $rc == 65 ]] || { echo "bad reference: exit $rc"; exit 1; }
echo "usar-slam and usar-eval behave"
