#!/usr/bin/env bash
# The stress suite (tests/stress.rs, every case #[ignore]): strikes at 2× and 3× the study's
# fastest speed, a bed of the smallest fragments struck, fragments inserted into the packed bed,
# the largest stable step_factor by bisection, and a 40-minute run of run 1. Each case writes a
# row to target/stress/CASE.md; this script collects them into docs/stability.md. Then the
# sweep of every numeric key of the study scenes and the other fixtures at 0, -1, 1e-300, 1e300,
# inf and nan (tests/extremes.rs, ignored: about 15 minutes on 2 cores).
# Usage: scripts/stress.sh [TEST-THREADS=1]   (about 1.5 hours on one core, then the sweep)
set -euo pipefail
cd "$(dirname "$0")/.."
threads="${1:-1}"
rm -f target/stress/*.md
status=0
cargo test --release --test stress -- --ignored --test-threads "$threads" || status=$?
{
  echo "# Stability: the stress suite"
  echo
  echo "Made by \`scripts/stress.sh\` on $(date -u +%Y-%m-%d) ($(nproc) cores; each case on one thread,"
  echo "run side by side with other jobs, so wall times are upper bounds). Engine: $(git rev-parse --short HEAD)."
  echo "Residual: worst |energy_residual| at a strike's end over the ball's energy fed in (over the bed's"
  echo "energy for the inserted fragments). Engulfed: most spheres at once with their centre inside another body."
  echo
  echo "| case | outcome | strikes | particles | worst overlap ratio | engulfed | worst residual | injected | airborne at the end | largest speed at the end (m/s) | placement skips | wall time | notes |"
  echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
  for c in 2x 3x fine-bed inserted step long; do
    if [ -f "target/stress/$c.md" ]; then cat "target/stress/$c.md"; else echo "| $c | did not run or failed (see the test output) | | | | | | | | | | | |"; fi
  done
} > docs/stability.md
echo "wrote docs/stability.md"
cargo test --release --test extremes -- --ignored || status=$?
exit $status
