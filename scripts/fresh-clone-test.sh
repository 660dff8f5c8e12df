#!/usr/bin/env bash
# The README's test command from a fresh clone inside a private (0700) folder, with a fresh
# target folder and CI=1 (so the tmpfs and Slurm tests must run), N times in a row. This is how
# the faults issue's "passes from a clone in a 0700 directory" was checked. Needs root.
#   scripts/fresh-clone-test.sh [N=1]
# One line per run in target/fresh-clone-test.txt: the folder (kept, with its log), exit status,
# seconds.
set -u
cd "$(dirname "$0")/.."
repo="$(pwd)"
mkdir -p target
for k in $(seq 1 "${1:-1}"); do
  d=$(mktemp -d)   # mode 0700, as /root is
  git clone -q "$repo" "$d/co"
  start=$(date +%s)
  (cd "$d/co" && CI=1 bash -c 'scripts/setup.sh && cargo fmt --check && cargo clippy --release -- -D warnings && cargo test --release && scripts/test-slurm.sh') > "$d/log" 2>&1
  rc=$?
  echo "run $k: $d, exit $rc, $(( $(date +%s) - start )) s" | tee -a "$repo/target/fresh-clone-test.txt"
done
