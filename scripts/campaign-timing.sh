#!/usr/bin/env bash
# Members in parallel against threads in parallel: 4 members x 3 strikes of run 3 (bed seeds 1-4)
# with `campaign run --jobs 2` and threads = 1, against the same members one after another with
# threads = 2, alternated ROUNDS times (default 5), fresh folders each time. Prints wall times.
set -euo pipefail
cd "$(dirname "$0")/.."
rounds="${1:-5}"
cargo build --release --quiet
engine="$(pwd)/target/release/dembreak"
work="$(mktemp -d /tmp/dembreak-campaign-timing.XXXXXX)"
trap 'rm -rf "$work"' EXIT
for t in 1 2; do
  cat > "$work/t$t.toml" <<EOT
name = "timing-t$t"
out = "out-t$t"
threads = $t
checkpoint_every = 3
[[group]]
scene = "$(pwd)/data/scenes/paper-run3.toml"
seeds = [1, 2, 3, 4]
strikes = 3
EOT
done
for round in $(seq 1 "$rounds"); do
  for t in 1 2; do
    rm -rf "$work/out-t$t"
    jobs=$((t == 1 ? 2 : 1))
    s=$(date +%s.%N)
    "$engine" campaign run "$work/t$t.toml" --jobs "$jobs" --quiet
    e=$(date +%s.%N)
    printf 'round %d: --jobs %d x %d thread(s): %.1f s\n' "$round" "$jobs" "$t" "$(echo "$e - $s" | bc)"
  done
done
