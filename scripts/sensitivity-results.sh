#!/usr/bin/env bash
# Issue 31's results: stage every sensitivity campaign's finished members
# (scripts/study-results.sh DIR), analyse each campaign's committed members into
# docs/study/sensitivity/NAME (the run-1 extension together with the λ experiment's eight run-1
# members, so its row is run 1 from all seeds finished so far), and write the comparison
# docs/study/sensitivity.md (scripts/sensitivity.py). tests/sensitivity_reproduces.rs re-runs
# each analysis from its members.txt and compares kinetics.csv byte for byte.
#
#   ENGINE=target/release/dembreak scripts/sensitivity-results.sh
#
# A campaign still running is analysed from the members finished so far; members.txt and the
# write-up's table say how many.
set -euo pipefail
cd "$(dirname "$0")/.."
engine="${ENGINE:-target/release/dembreak}"
for c in run1-extension strength fines at-bed stiff; do
  dir=data/sensitivity/$c
  [ -f "$dir/campaign.json" ] || continue
  ENGINE="$engine" scripts/study-results.sh "$dir" > /dev/null
  members=$(git ls-files "$dir" | grep '/impacts.csv$' | xargs -r -n1 dirname | sort)
  [ -n "$members" ] || continue
  if [ "$c" = run1-extension ]; then
    members=$(printf '%s\n' $(grep '/paper-run1-seed' docs/study/members.txt) $members)
  fi
  out=docs/study/sensitivity/$c
  rm -rf "$out"
  mkdir -p "$out"
  echo "$members" > "$out/members.txt"
  # shellcheck disable=SC2086
  "$engine" analyze $members --out "$out" > /dev/null
  # The tables, and the two figures the comparison reads; the per-run PSD, PBM and energy
  # figures stay out of git (analyze writes them again from members.txt).
  find "$out" -name '*.png' ! -name topsize.png ! -name lambda_energy.png -delete
  # The top size's exposure strike by strike (its finished members).
  python3 scripts/exposure.py "$dir" > "$out/exposure.md"
  echo "analysed $c: $(echo "$members" | wc -l) members"
done
python3 scripts/sensitivity.py > docs/study/sensitivity.md
git add docs/study/sensitivity docs/study/sensitivity.md
