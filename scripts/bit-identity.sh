#!/usr/bin/env bash
# Are two builds of dembreak bit-identical? Runs the same cases with both binaries and compares
# every CSV (`cmp`) and final.h5 (`h5diff`): the small fixture scenes, both LAMMPS peer cases
# (`dembreak peer-case`, written once by OLD) and 3 strikes of paper run 1.
#
#   scripts/bit-identity.sh OLD_BINARY [NEW_BINARY=target/release/dembreak]
#
# Outputs under target/bitid/{old,new}/CASE; OLD's are reused while the binary is unchanged.
# Exit 1 and a list of the differing files when anything differs.
set -euo pipefail
cd "$(dirname "$0")/.."
OLD=$(realpath "$1"); NEW=$(realpath "${2:-target/release/dembreak}")
OUT=target/bitid
THREADS=${THREADS:-2}
mkdir -p "$OUT/cases"
for c in polydisperse tiles; do
  [ -f "$OUT/cases/$c/case.toml" ] || "$OLD" peer-case "$c" --out "$OUT/cases/$c" --dt 2e-5 --time 0.1 >/dev/null
done
cases=(small-strike:data/scenes/small-strike.toml:
       small-strike-slow:data/scenes/small-strike-slow.toml:
       polydisperse:$OUT/cases/polydisperse/case.toml:
       tiles:$OUT/cases/tiles/case.toml:
       run1-3:data/scenes/paper-run1.toml:3)
sum_old=$(sha256sum "$OLD" | cut -c1-16)
status=0
shopt -s nullglob
for spec in "${cases[@]}"; do
  IFS=: read -r name scene strikes <<< "$spec"
  extra=(); [ -n "$strikes" ] && extra=(--impacts "$strikes")
  for side in old new; do
    bin=$([ $side = old ] && echo "$OLD" || echo "$NEW")
    dir=$OUT/$side/$name
    if [ $side = old ] && [ -f "$dir/.done-$sum_old" ]; then continue; fi
    rm -rf "$dir"
    "$bin" run "$scene" --out "$dir" --threads "$THREADS" --quiet "${extra[@]}" > "$OUT/$side-$name.log" 2>&1
    [ $side = old ] && touch "$dir/.done-$sum_old"
  done
  for f in "$OUT"/old/"$name"/*.csv; do
    b=$(basename "$f")
    cmp -s "$f" "$OUT/new/$name/$b" || { echo "DIFFERS: $name/$b"; status=1; }
  done
  if ! h5diff "$OUT/old/$name/final.h5" "$OUT/new/$name/final.h5" >/dev/null 2>&1; then
    # h5diff exits 2 on attributes it cannot compare (variable-length strings); count real ones.
    diffs=$(h5diff "$OUT/old/$name/final.h5" "$OUT/new/$name/final.h5" 2>&1 | grep -c "differences found" || true)
    [ "$diffs" -gt 0 ] && { echo "DIFFERS: $name/final.h5 ($diffs objects)"; status=1; }
  fi
  csvs=("$OUT"/old/"$name"/*.csv)
  echo "$name: compared ${#csvs[@]} CSVs and final.h5"
done
[ $status = 0 ] && echo "bit-identical" || echo "NOT bit-identical"
exit $status
