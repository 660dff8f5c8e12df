#!/usr/bin/env bash
# The study's four runs (data/scenes/paper-run1..4.toml), measured side by side:
#   peak mode (breakage.replace_at = "peak", the default; crush on) over bed seeds 1..SEEDS,
#   peak mode with breakage.crush = false (the pure study model) for seed 1,
#   opening mode ("opening", the old behaviour; crush on) for seed 1,
# STRIKES strikes each, two runs at a time with --threads 1 each. A run that would take longer
# than LIMIT minutes is stopped (SIGINT: it writes interrupted.h5 and keeps the strikes it
# finished) and the table says so. Runs already complete in OUT are not run again, so the
# script can be re-run to finish or to remake the table. It ends with `dembreak analyze`, which
# writes the kinetics table, the study table and the plots into OUT/analysis.
#
# Usage: scripts/study.sh [STRIKES=10] [SEEDS=4]
# Environment: STUDY_OUT (out/study), STUDY_LIMIT_MIN (20), STUDY_JOBS (2), STUDY_MODES
# ("peak nocrush opening"), STUDY_RUNS ("1 2 3 4").
set -euo pipefail
cd "$(dirname "$0")/.."
strikes="${1:-10}"
seeds="${2:-4}"
out="${STUDY_OUT:-out/study}"
limit="${STUDY_LIMIT_MIN:-20}"
jobs="${STUDY_JOBS:-2}"
modes="${STUDY_MODES:-peak nocrush opening}"
runs="${STUDY_RUNS:-1 2 3 4}"
cargo build --release --quiet
mkdir -p "$out/scenes" "$out/bin"
# A private copy of the binary: rebuilding the project while the study runs does not touch it.
bin="$out/bin/dembreak"
cp target/release/dembreak "$bin"

# One scene per (mode, run, seed): the study scene with bed.seed = run.seed = SEED and the mode
# (peak, nocrush = peak without crushing, opening).
make_scene() {
  local mode=$1 run=$2 seed=$3 file=$4
  python3 - "$mode" "$run" "$seed" "$file" <<'PY'
import re, sys
mode, run, seed, file = sys.argv[1:]
text = open(f"data/scenes/paper-run{run}.toml").read()
text = re.sub(r'(?m)^name = "([^"]*)"', f'name = "paper-run{run}-{mode}"', text)
text = re.sub(r'(?ms)(^\[bed\].*?^seed = )\d+', rf'\g<1>{seed}', text)
text = re.sub(r'(?ms)(^\[run\].*?^seed = )\d+', rf'\g<1>{seed}', text)
keys = {"peak": 'replace_at = "peak"\ncrush = true', "nocrush": 'replace_at = "peak"\ncrush = false',
        "opening": 'replace_at = "opening"\ncrush = true'}[mode]
text = re.sub(r'(?m)^events = "ball"$', f'events = "ball"\n{keys}', text)
open(file, "w").write(text)
PY
}

# Run one case unless it is complete; record its wall time and outcome in DIR/study.txt.
one() {
  local mode=$1 run=$2 seed=$3
  local name="run${run}-${mode}-seed${seed}"
  local dir="$out/$name" scene="$out/scenes/$name.toml"
  if [ -f "$dir/study.txt" ]; then echo "$name: done before ($(cat "$dir/study.txt"))"; return; fi
  make_scene "$mode" "$run" "$seed" "$scene"
  rm -rf "$dir"
  local t0=$SECONDS status=0
  timeout -s INT "$((limit * 60))" "$bin" run "$scene" --impacts "$strikes" --threads 1 --quiet --out "$dir" \
    > "$out/$name.log" 2>&1 || status=$?
  local wall=$((SECONDS - t0))
  local done_strikes=$(($(wc -l < "$dir/impacts.csv") - 1))
  local outcome="complete"
  if [ "$status" -eq 130 ]; then outcome="stopped at strike $done_strikes by the ${limit}-minute limit";
  elif [ -f "$dir/diagnostic.h5" ]; then outcome="stopped by a guard in strike $((done_strikes + 1)): $(tail -1 "$out/$name.log" | cut -c1-200)";
  elif [ "$status" -ne 0 ]; then outcome="failed (exit $status), $done_strikes strikes"; fi
  echo "wall_s=$wall strikes=$done_strikes outcome=$outcome" > "$dir/study.txt"
  echo "$name: $outcome, $done_strikes strikes in ${wall} s"
}

# The queue: peak seeds 1 and 2 first (the comparison table), then the other modes for seed 1,
# then more seeds; the longest run of each group first.
queue=()
for seed in $(seq 1 "$((seeds < 2 ? seeds : 2))"); do
  for run in $runs; do [[ " $modes " == *" peak "* ]] && queue+=("peak $run $seed"); done
done
for mode in nocrush opening; do
  for run in $runs; do [[ " $modes " == *" $mode "* ]] && queue+=("$mode $run 1"); done
done
for seed in $(seq 3 "$seeds"); do
  for run in $runs; do [[ " $modes " == *" peak "* ]] && queue+=("peak $run $seed"); done
done
export -f one make_scene
export out strikes limit bin
printf '%s\n' "${queue[@]}" | xargs -P "$jobs" -I{} bash -c 'one {}'

"$bin" analyze "$out"/run*-seed*/ --out "$out/analysis"
