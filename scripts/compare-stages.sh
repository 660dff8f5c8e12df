#!/usr/bin/env bash
# Builds of dembreak side by side on both LAMMPS peer cases, by the run's own stage times
# (`run.json` `stage_seconds`): less noisy on a VM than whole-process wall time, which also
# counts the scene read and the output writes. Binaries alternated within every repetition;
# prints per case and binary the median of each hot stage and of the stage sum (the shares
# `full_builds` and `commits` are inside `neighbours` and `end_step`, so not added again).
#
#   scripts/compare-stages.sh THREADS REPS BINARY...
#
# Cases as scripts/compare-binaries.sh writes them (T=0.1 s, dt 2e-5; written by the first
# binary when missing). Stop other work on the machine first (SIGSTOP a campaign's members and
# SIGCONT them afterwards: nothing changes in their results).
set -euo pipefail
cd "$(dirname "$0")/.."
n=$1; reps=$2; shift 2
T=${T:-0.1}
OUT=target/compare-t$T
mkdir -p "$OUT"
for c in polydisperse tiles; do
  [ -f "$OUT/$c/case.toml" ] || "$1" peer-case "$c" --out "$OUT/$c" --dt 2e-5 --time "$T" >/dev/null
done
csv="$OUT/stages-$n.csv"
: > "$csv"
for rep in $(seq "$reps"); do
  for c in polydisperse tiles; do
    for b in "$@"; do
      rm -rf "$OUT/$c/run-stages"
      "$b" run "$OUT/$c/case.toml" --out "$OUT/$c/run-stages" --threads "$n" --quiet
      python3 -c "
import json, sys
s = json.load(open('$OUT/$c/run-stages/run.json'))['stage_seconds']
print('$b', '$c', s['kick_drift'], s['neighbours'], s['pair_pass'], s['particle_pass'],
      sum(v for k, v in s.items() if k not in ('full_builds', 'commits')), sep=',')" >> "$csv"
    done
  done
done
python3 - "$csv" <<'PY'
import csv, statistics as st, collections, sys
d = collections.defaultdict(list)
for r in csv.reader(open(sys.argv[1])):
    d[(r[1], r[0])].append([float(x) for x in r[2:]])
print("| case | binary | kick-drift | neighbours | pair pass | particle pass | stage sum (min) s |")
print("| --- | --- | --- | --- | --- | --- | --- |")
for (case, b), v in sorted(d.items()):
    m = [st.median(c) for c in zip(*v)]
    print(f"| {case} | {b} | {m[0]:.3f} | {m[1]:.3f} | {m[2]:.3f} | {m[3]:.3f} | {m[4]:.3f} ({min(x[4] for x in v):.3f}) |")
PY
