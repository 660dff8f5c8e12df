#!/usr/bin/env bash
# The accuracy–cost study: error against the finest setting, and cost, as time.step_factor
# grows (benches/accuracy_cost.rs): binary Hertz impacts (closed form) and one strike of the
# study's run 1 on a settled bed (no breakage). Writes OUT/binary.csv, OUT/strike.csv and
# OUT/accuracy-cost.png. The breakage workload (10 strikes of run 1 over 4 bed seeds, old and
# new settings side by side) is the readme-table campaign's peak runs (data/campaigns/readme-table.toml); see docs/performance.md.
#
# Usage: scripts/accuracy-cost.sh [OUT=out/accuracy-cost] [FACTORS=0.05,0.075,0.1,0.15,0.2,0.25,0.3,0.4,0.5]
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-out/accuracy-cost}"
factors="${2:-0.05,0.075,0.1,0.15,0.2,0.25,0.3,0.4,0.5}"
cargo bench --bench accuracy_cost -- --out "$out" --factors "$factors"
column -s, -t < "$out/binary.csv"
echo
column -s, -t < "$out/strike.csv"
