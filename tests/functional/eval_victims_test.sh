#!/usr/bin/env bash
# usar-eval victims on a hand-made mission: the paper's rule (1 m, each
# victim once, ranked by confidence), the report, the plot, and bad files.
set -euo pipefail
eval_bin=$1
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT

cat >"$dir/truth.json" <<'JSON'
{"format": "usard-truth", "version": 1, "scenario": "hand-made", "scenario_seed": 1,
 "victims": [{"id": "v1", "posture": "standing", "position_map": [0, 0, 0.3]},
             {"id": "v2", "posture": "lying", "position_map": [10, 0, 0.3]},
             {"id": "v3", "posture": "sitting", "position_map": [0, 10, 0.3]}],
 "posters": [{"id": "poster1", "position_map": [5, 5.5, 1.4]}],
 "hazmat_signs": [], "mannequins": [], "heat_sources": []}
JSON
# By confidence: a hit on v1, a second estimate of v1, one at the poster,
# a hit on v2; and one the operator discarded, which is left out.
cat >"$dir/victims.json" <<'JSON'
{"frame": "map", "victims": [
 {"id": 4, "state": "active", "x_m": 10.8, "y_m": 0, "z_m": 1.8, "confidence": 0.6},
 {"id": 1, "state": "active", "x_m": 0.2, "y_m": 0.1, "z_m": 1.0, "confidence": 0.9},
 {"id": 3, "state": "active", "x_m": 5, "y_m": 5, "z_m": 0.5, "confidence": 0.7},
 {"id": 2, "state": "pending", "x_m": -0.3, "y_m": 0, "z_m": 0.5, "confidence": 0.8},
 {"id": 9, "state": "discarded", "x_m": 0, "y_m": 10, "z_m": 0.5, "confidence": 0.95}]}
JSON
out=$("$eval_bin" victims --estimate "$dir/victims.json" --truth "$dir/truth.json" --plot "$dir/pr.png" --threshold 0.75)
echo "$out"
expect() { grep -qF -- "$1" <<<"$out" || { echo "missing: $1"; exit 1; }; }
expect "4 estimates (1 discarded by the operator left out) of 3 true victims"
expect "AP 0.500   max recall 0.667"
expect "at confidence >= 0.75: precision 0.500, recall 0.333 (2 shown, 1 false)"
expect "v1           standing   found by 1 (confidence 0.90), 0.22 m off"
expect "v3           sitting    MISSED"
expect "false positives near: duplicate 1 posters 1"
test -s "$dir/pr.png"

json=$("$eval_bin" victims --estimate "$dir/victims.json" --truth "$dir/truth.json" --json)
grep -q '"average_precision": 0.5' <<<"$json" || { echo "--json: no AP 0.5"; exit 1; }

# Bad input: a missing file (66), a file that is not the truth (65).
rc=0; "$eval_bin" victims --estimate "$dir/none.json" --truth "$dir/truth.json" 2>"$dir/err" || rc=$?
[[ $rc == 66 ]] || { echo "missing file: exit $rc"; exit 1; }
rc=0; "$eval_bin" victims --estimate "$dir/victims.json" --truth "$dir/victims.json" 2>"$dir/err" || rc=$?
[[ $rc == 65 ]] || { echo "wrong truth file: exit $rc"; exit 1; }
grep -q "not a usard truth file" "$dir/err"
echo "usar-eval victims: all checks passed"
