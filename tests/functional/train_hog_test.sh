#!/usr/bin/env bash
# usar-train-hog as a user runs it: PETS 2009 frames with their MOTChallenge
# boxes in, a calibrated model out that beats chance on held-out frames;
# distinct exits on bad input. Release builds only (tests/CMakeLists.txt).
set -euo pipefail
train=$1 data=$2 sim=$3 scenarios=$4
# Every 12th PETS frame (AP 0.52 against every 8th's 0.60) and every 10th
# render frame (6 positives): 55 s where the denser sampling took 90 s.
pets=(--frame-step 12) render=(--every 10) mining=() min_ap=0.3 min_positives=4
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

"$train" --video "$data/pets09-s2l1/vtest.avi" --gt "$data/pets09-s2l1/gt.txt" --out "$out/m.yml" \
  "${pets[@]}" "${mining[@]}" --rounds 1 --threads 2 >"$out/stdout" 2>"$out/stderr" || { cat "$out/stderr"; exit 1; }
cat "$out/stdout"
grep -q '^%YAML:1.0' "$out/m.yml" || { echo "not an OpenCV YAML model"; exit 1; }
grep -q 'usardPlattA' "$out/m.yml" || { echo "no calibration in the model"; exit 1; }
# The held-out AP must be far from a detector that finds nothing.
ap=$(awk '/^validation:/ { for (i = 1; i <= NF; ++i) if ($i == "AP") { v = $(i + 1); sub(",", "", v); print v } }' "$out/stdout")
awk -v ap="$ap" -v min="$min_ap" 'BEGIN { exit !(ap > min) }' || { echo "validation AP $ap"; exit 1; }
# Platt's slope: higher scores, higher probability.
awk '/^Platt:/ { a = $3; sub(",", "", a); exit !(a < 0) }' "$out/stdout" || { echo "Platt slope not negative"; exit 1; }
grep -q 'hard negatives\|round 1' "$out/stderr" || { echo "no mining round reported"; exit 1; }

# From usar-sim annotations: the standing victims are the positives.
"$sim" render --scenario "$scenarios/office-loop.yaml" "${render[@]}" --out "$out/render" >/dev/null
"$train" --sim "$out/render" "${mining[@]}" --window daimler --rounds 1 --negatives-per-frame 4 --out "$out/sim.yml" \
  >"$out/sim-stdout" 2>"$out/sim-stderr" || { cat "$out/sim-stderr"; exit 1; }
cat "$out/sim-stdout"
positives=$(sed -n 's/^usar-train-hog: \([0-9]*\) positives.*/\1/p' "$out/sim-stderr")
((positives >= min_positives)) || { echo "only ${positives:-no} positives from the render"; exit 1; }
grep -q '^%YAML:1.0' "$out/sim.yml" || { echo "no model from the render"; exit 1; }
grep -q "winSize: \[ 48, 96 \]" "$out/sim.yml" || { echo "not a 48x96 model"; exit 1; }

# Bad input: usage 64, missing input 66.
set +e
"$train" --video "$data/pets09-s2l1/vtest.avi" --out "$out/x.yml" >/dev/null 2>&1
[[ $? == 64 ]] || { echo "no --gt: expected exit 64"; exit 1; }
"$train" --video "$out/none.avi" --gt "$data/pets09-s2l1/gt.txt" --out "$out/x.yml" >/dev/null 2>&1
[[ $? == 66 ]] || { echo "missing video: expected exit 66"; exit 1; }
"$train" --sim "$out/empty" --out "$out/x.yml" >/dev/null 2>&1
[[ $? == 66 ]] || { echo "missing render folder: expected exit 66"; exit 1; }
echo "usar-train-hog: ok"
