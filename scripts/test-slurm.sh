#!/usr/bin/env bash
# The campaign runner through a real Slurm: start the local one-node Slurm (scripts/slurm-local.sh),
# submit a small campaign (2 members x 3 strikes of the 8-sphere fixture) whose wall budget stops
# every member at each strike boundary, so each is stopped and resumed by the scheduler, wait
# (bounded: fails after 4 minutes), then compare every member's CSVs (cmp) and final.h5 (h5diff)
# with a local `campaign run` of the same members. Stops Slurm, if it started it, whatever happened.
# Needs root and Debian's package registry (to install slurm-wlm and munge); elsewhere it skips with
# one line, except under CI, where it must run.
set -euo pipefail
cd "$(dirname "$0")/.."
root="$(pwd)"
if [ "$(id -u)" -ne 0 ] || ! command -v apt-get >/dev/null; then
  if [ -n "${CI:-}" ]; then echo "test-slurm: needs root and apt-get, and CI is set" >&2; exit 1; fi
  echo "test-slurm: skipped (needs root and apt-get to run a local Slurm)"
  exit 0
fi
cargo build --release --quiet
engine="$root/target/release/dembreak"
work="$(mktemp -d /tmp/dembreak-test-slurm.XXXXXX)"
started=0
cleanup() {
  local status=$?
  if [ "$started" -eq 1 ]; then scripts/slurm-local.sh stop >/dev/null || true; fi
  if [ "$status" -eq 0 ]; then rm -rf "$work"; else echo "test-slurm: FAILED; files kept in $work" >&2; fi
}
trap cleanup EXIT
if ! scripts/slurm-local.sh status | grep -q "slurmctld: running"; then
  scripts/slurm-local.sh start
  started=1
fi
eval "$(scripts/slurm-local.sh env)"

for where in slurm local; do
  cat > "$work/$where.toml" <<EOF
name = "slurm-test"
out = "$where"
checkpoint_every = 1
[[group]]
scene = "$root/data/scenes/small-strike-slow.toml"
seeds = [1, 2]
strikes = 3
EOF
done

# Through Slurm: a budget of 0 s stops each member at its first strike boundary, every round.
"$engine" campaign slurm "$work/slurm.toml" --time 00:05:00 --stop-after 0 --max-resubmits 6 --submit
deadline=$((SECONDS + 240))
while :; do
  if [ -z "$("$engine" campaign status "$work/slurm" --unfinished)" ] && [ -z "$(squeue -h -o %i)" ]; then
    break
  fi
  if [ "$SECONDS" -gt "$deadline" ]; then
    echo "test-slurm: the campaign did not finish within 4 minutes" >&2
    squeue >&2 || true
    "$engine" campaign status "$work/slurm" >&2 || true
    tail -n 5 "$work"/slurm/slurm/*.out >&2 || true
    exit 1
  fi
  sleep 1
done
"$engine" campaign status "$work/slurm"

# The same members locally, run straight.
"$engine" campaign run "$work/local.toml" --quiet

fail=0
if ! grep -q "every member is done" "$work"/slurm/slurm/*.out; then
  echo "test-slurm: no controller found every member done" >&2; fail=1
fi
[ -f "$work/slurm/analysis/kinetics.csv" ] && echo "test-slurm: the last controller ran analyze: $work/slurm/analysis"
for m in small-strike-slow-seed1 small-strike-slow-seed2; do
  inv=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['invocations'])" "$work/slurm/$m/member.json")
  if [ "$inv" -lt 2 ]; then echo "test-slurm: $m ran in $inv invocation(s): never stopped and resumed" >&2; fail=1; fi
  for f in impacts.csv collisions.csv losses.csv; do
    cmp "$work/slurm/$m/$f" "$work/local/$m/$f" || fail=1
  done
  h5diff "$work/slurm/$m/final.h5" "$work/local/$m/final.h5" >"$work/h5diff.txt" || { cat "$work/h5diff.txt"; fail=1; }
  echo "test-slurm: $m: $inv scheduler invocations, outputs identical to the local run"
done
[ "$fail" -eq 0 ] || exit 1
echo "test-slurm: passed"
