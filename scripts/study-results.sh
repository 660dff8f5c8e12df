#!/usr/bin/env bash
# Stage the small results of a campaign's finished members for a commit (the λ campaign's,
# data/study, by default; or DIR, e.g. data/sensitivity/strength): for each member of
# data/study that `campaign status` calls done, gzip collisions.csv to collisions.csv.gz and
# `git add` impacts.csv, losses.csv, collisions.csv.gz, scene.toml, run.json and member.json
# (HDF5 snapshots and the raw collisions.csv stay out of git: .gitignore).
set -euo pipefail
cd "$(dirname "$0")/.."
dir="${1:-data/study}"
engine="${ENGINE:-target/release/dembreak}"
git add -f "$dir/campaign.json"
"$engine" campaign status "$dir" | awk '$NF == "done" {print $1}' | while read -r m; do
  d="$dir/$m"
  [ -f "$d/collisions.csv" ] && gzip -9 -n -c "$d/collisions.csv" > "$d/collisions.csv.gz"
  git add -f "$d/impacts.csv" "$d/losses.csv" "$d/collisions.csv.gz" "$d/scene.toml" "$d/run.json" "$d/member.json"
  echo "staged $m"
done

# Other campaign folders (data/sensitivity/*): staged only, analysed when complete.
[ "$dir" = data/study ] || exit 0

# Analyse the finished members into docs/study (the write-up's tables and figures), and record
# which members it used: tests/study_reproduces.rs re-runs exactly this and compares kinetics.csv.
members=$(git ls-files "$dir" | grep '/impacts.csv$' | xargs -n1 dirname | sort)
if [ -n "$members" ]; then
  echo "$members" > docs/study/members.txt
  # shellcheck disable=SC2086
  "$engine" analyze $members --out docs/study
  python3 scripts/exposure.py "$dir" > docs/study/exposure.md
  python3 scripts/lambda-trend.py docs/study/kinetics.csv > docs/study/lambda-trend.md
  git add docs/study
fi
