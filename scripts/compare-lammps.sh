#!/usr/bin/env bash
# dembreak against LAMMPS GRANULAR, side by side on this machine, from the same start states at
# equal dt (the performance issue's table).
#
#   scripts/compare-lammps.sh [REPS=5]
#
# Cases (`dembreak peer-case`, src/peer.rs): a settled polydisperse bed (feed + four fragment
# classes) with the study's ball, and 10 x 10 tiles of the study's settled bed with a ball each;
# the ball is an ordinary steel sphere in both engines. Each engine runs at its own neighbour
# defaults: LAMMPS with the 8 mm skin and `neighbor multi` of ../shared/peers/lammps/, dembreak
# with its margins. Every run is a whole process, timed by wall clock; the runs of one repetition
# go round all configurations in turn (so slow phases of the machine hit all of them), and the
# table gives the median of REPS with the spread (min–max) as the machine's noise.
#
# Needs Debian's `lammps` (installed here if missing) and mpirun for the 2-rank runs.
# Writes target/peer/ (cases, logs, times.csv) and prints a Markdown table.
set -euo pipefail
cd "$(dirname "$0")/.."
REPS=${1:-5}
DT=${DT:-2e-5}
T=${T:-0.1}
PEERS=${PEERS:-$(cd .. && pwd)/shared/peers/lammps}
OUT=target/peer
[ -f "$PEERS/in.impact" ] || { echo "compare-lammps: no LAMMPS inputs in $PEERS (set PEERS)" >&2; exit 2; }
if ! command -v lmp >/dev/null || ! command -v mpirun >/dev/null; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq lammps openmpi-bin
fi
cargo build --release -q
ROOT=$PWD
BIN=$ROOT/target/release/dembreak
mkdir -p "$OUT"
for c in polydisperse tiles; do
  [ -f "$OUT/$c/case.data" ] || "$BIN" peer-case "$c" --out "$OUT/$c" --dt "$DT" --time "$T"
done

now() { date +%s.%N; }
# run ENGINE CASE THREADS: one whole-process run, prints its wall time (s).
run() {
  local engine=$1 c=$2 n=$3 t0 t1 neigh
  neigh=$([ "$c" = polydisperse ] && echo in.neigh_multi3 || echo in.neigh_multi2)
  t0=$(now)
  if [ "$engine" = dembreak ]; then
    rm -rf "$OUT/$c/run"
    "$BIN" run "$OUT/$c/case.toml" --out "$OUT/$c/run" --threads "$n" --quiet > "$OUT/$c/dembreak-$n.log" 2>&1
  else
    local mpi=()
    [ "$n" -gt 1 ] && mpi=(mpirun --allow-run-as-root --oversubscribe -np "$n")
    (cd "$PEERS" && "${mpi[@]}" lmp -in in.impact -echo none -screen none -nocite -log none \
      -var data "$ROOT/$OUT/$c/case.data" -var dt "$DT" -var T "$T" -var skin 0.008 \
      -var neigh "$neigh" -var lost warn) > "$OUT/$c/lammps-$n.log" 2>&1 \
      || { echo "compare-lammps: LAMMPS failed on $c ($n ranks): see $OUT/$c/lammps-$n.log" >&2; exit 1; }
  fi
  t1=$(now)
  awk "BEGIN { printf \"%.3f\", $t1 - $t0 }"
}

echo "case,engine,threads,rep,wall_s" > "$OUT/times.csv"
for rep in $(seq "$REPS"); do
  for c in polydisperse tiles; do
    for n in 1 2; do
      for e in lammps dembreak; do
        w=$(run "$e" "$c" "$n")
        echo "$c,$e,$n,$rep,$w" >> "$OUT/times.csv"
        echo "rep $rep: $c $e $n: $w s" >&2
      done
    done
  done
done

python3 - "$OUT/times.csv" "$OUT" <<'EOF'
import csv, statistics, sys, os
rows = list(csv.DictReader(open(sys.argv[1])))
t = {}
for r in rows:
    t.setdefault((r["case"], r["engine"], int(r["threads"])), []).append(float(r["wall_s"]))
def n_spheres(c):
    with open(os.path.join(sys.argv[2], c, "case.data")) as f:
        for line in f:
            if line.strip().endswith("atoms"):
                return int(line.split()[0])
med = {k: statistics.median(v) for k, v in t.items()}
print("| case | LAMMPS 1 rank | LAMMPS 2 ranks | dembreak 1 thread | dembreak 2 threads | LAMMPS / dembreak, 1 | LAMMPS / dembreak, 2 | dembreak 2-thread speed-up |")
print("| --- | --- | --- | --- | --- | --- | --- | --- |")
for c in ("polydisperse", "tiles"):
    cell = lambda e, n: f"{med[(c, e, n)]:.2f} s ({min(t[(c, e, n)]):.2f}–{max(t[(c, e, n)]):.2f})"
    print(f"| {c}, {n_spheres(c):,} spheres | {cell('lammps', 1)} | {cell('lammps', 2)} | {cell('dembreak', 1)} | "
          f"{cell('dembreak', 2)} | {med[(c, 'lammps', 1)] / med[(c, 'dembreak', 1)]:.2f} | "
          f"{med[(c, 'lammps', 2)] / med[(c, 'dembreak', 2)]:.2f} | {med[(c, 'dembreak', 1)] / med[(c, 'dembreak', 2)]:.2f} |")
print(f"\nMedian of {len(next(iter(t.values())))} whole-process wall times each (min–max in brackets: the machine's noise).")
EOF
