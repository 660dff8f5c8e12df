#!/usr/bin/env bash
# Two builds of dembreak timed side by side: both LAMMPS peer cases (`dembreak peer-case`,
# written once by OLD) at 1 and 2 threads, whole-process wall time, OLD and NEW alternated within
# every repetition so slow phases of the machine hit both. Prints the median (min–max) per
# configuration and the ratio of the medians, NEW / OLD.
#
#   scripts/compare-binaries.sh OLD_BINARY [NEW_BINARY=target/release/dembreak] [REPS=5]
#
# T=0.3 makes longer cases (simulated seconds; default 0.1 as in compare-lammps.sh).
# Stop other work on the machine first (a running campaign: SIGTERM it, it resumes).
set -euo pipefail
cd "$(dirname "$0")/.."
OLD=$(realpath "$1"); NEW=$(realpath "${2:-target/release/dembreak}"); REPS=${3:-5}
T=${T:-0.1}
OUT=target/compare-t$T
mkdir -p "$OUT"
for c in polydisperse tiles; do
  [ -f "$OUT/$c/case.toml" ] || "$OLD" peer-case "$c" --out "$OUT/$c" --dt 2e-5 --time "$T" >/dev/null
done
echo "case,threads,binary,rep,wall_s" > "$OUT/times.csv"
for rep in $(seq "$REPS"); do
  for c in polydisperse tiles; do
    for n in 1 2; do
      for side in old new; do
        bin=$([ $side = old ] && echo "$OLD" || echo "$NEW")
        rm -rf "$OUT/$c/run-$side"
        t0=$(date +%s.%N)
        "$bin" run "$OUT/$c/case.toml" --out "$OUT/$c/run-$side" --threads "$n" --quiet
        t1=$(date +%s.%N)
        echo "$c,$n,$side,$rep,$(awk "BEGIN { printf \"%.3f\", $t1 - $t0 }")" >> "$OUT/times.csv"
      done
    done
  done
done
python3 - "$OUT/times.csv" <<'PY'
import csv, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1])))
print("| case | threads | old median (min–max) s | new median (min–max) s | new / old |")
print("| --- | --- | --- | --- | --- |")
for case in ("polydisperse", "tiles"):
    for n in ("1", "2"):
        t = {s: [float(r["wall_s"]) for r in rows if r["case"] == case and r["threads"] == n and r["binary"] == s] for s in ("old", "new")}
        m = {s: statistics.median(v) for s, v in t.items()}
        fmt = lambda s: f"{m[s]:.2f} ({min(t[s]):.2f}–{max(t[s]):.2f})"
        print(f"| {case} | {n} | {fmt('old')} | {fmt('new')} | {m['new'] / m['old']:.3f} |")
PY
