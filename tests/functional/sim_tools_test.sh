#!/usr/bin/env bash
# usar-sim generate and carmen as a user runs them: a generated building
# that the simulator drives, a CARMEN log of it that usar-slam reads and
# whose reference has one pose per scan, the generated-building suite of
# usar-eval on one building, and distinct exits on bad input.
set -euo pipefail
sim=$1 slam=$2 eval=$3
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

"$sim" generate --seed 5 --out "$out/b.yaml" >"$out/gen" || { cat "$out/gen"; exit 1; }
grep -Eq 'b.yaml: [0-9.]+ m x [0-9.]+ m, [0-9]+ corridors, .* victims' "$out/gen" || { cat "$out/gen"; exit 1; }
"$sim" generate --seed 5 --out "$out/again.yaml" >/dev/null
cmp -s "$out/b.yaml" "$out/again.yaml" || { echo "the same seed gave another building"; exit 1; }

"$sim" carmen --scenario "$out/b.yaml" --out "$out/b.log" --step 0.8 --beams 180 >"$out/car" || { cat "$out/car"; exit 1; }
scans=$(grep -c '^FLASER 180 ' "$out/b.log")
poses=$(grep -vc '^#' "$out/b.log.ref.txt")
[[ $scans -gt 50 && $scans == "$poses" ]] || { echo "$scans scans, $poses reference poses"; exit 1; }
"$slam" --carmen "$out/b.log" --out "$out/run" >"$out/slamlog" 2>&1 || { cat "$out/slamlog"; exit 1; }
[[ $(grep -vc '^#' "$out/run/trajectory.txt") == "$scans" ]] || { echo "usar-slam did not use every scan"; exit 1; }

"$eval" slam --generated-suite 1001 >"$out/suite" 2>"$out/suiteerr" || true
grep -Eq 'building-1001 +\| +[0-9.]+' "$out/suite" || { cat "$out/suite" "$out/suiteerr"; exit 1; }
grep -q 'over 1 runs: ATE median' "$out/suite" || { cat "$out/suite"; exit 1; }

# Bad input: an invalid scenario exits 78, an unwritable output 74, a bad seed list 64.
printf 'version: 1\nname: x\nworld: {walls: []}\n' >"$out/bad.yaml"
rc=0; "$sim" carmen --scenario "$out/bad.yaml" --out "$out/x.log" 2>"$out/err" || rc=$?
[[ $rc == 78 ]] || { echo "invalid scenario: exit $rc"; cat "$out/err"; exit 1; }
rc=0; "$sim" generate --seed 1 --out "$out/no/such/dir/b.yaml" 2>"$out/err" || rc=$?
[[ $rc == 74 ]] || { echo "unwritable output: exit $rc"; cat "$out/err"; exit 1; }
rc=0; "$eval" slam --generated-suite 20-10 2>"$out/err" || rc=$?
[[ $rc == 64 ]] || { echo "bad seed list: exit $rc"; cat "$out/err"; exit 1; }
echo "usar-sim generate and carmen behave"
