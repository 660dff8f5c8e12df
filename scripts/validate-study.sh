#!/usr/bin/env bash
# Long validation (not part of the quick suite): run the study's run 1 for N strikes (default
# 20) on all cores, then summarise what it wrote: per-strike particles, breakages, top mass,
# the mass ledger, and the injected energy of every breakage relative to its collision energy.
# Usage: scripts/validate-study.sh [STRIKES] [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
n="${1:-20}"
out="${2:-out/validate-run1}"
cargo build --release
time ./target/release/dembreak run data/scenes/paper-run1.toml --impacts "$n" --out "$out"
python3 - "$out" <<'PY'
import csv, sys
out = sys.argv[1]
rows = list(csv.DictReader(open(out + "/impacts.csv")))
feed = float(rows[0]["total_mass"])
print("strike  particles  breakages  top_mass_kg  fines_kg  max_overlap_ratio")
for r in rows:
    print(f'{r["impact"]:>6} {r["particles"]:>10} {r["breakages"]:>10} {float(r["top_mass"]):12.4e} {float(r["fines_mass"]):9.3e} {float(r["max_overlap_ratio"]):18.2f}')
worst = max(abs(float(r["total_mass"]) - feed) / feed for r in rows)
print(f"mass ledger: worst relative drift of total_mass {worst:.2e} (must stay below 1e-12)")
PY
python3 scripts/injected-energy.py "$out"
