#!/usr/bin/env bash
# The ledger's drift against the step: one strike from CHECKPOINT (a strike boundary) at the
# scene's step factor and at half of it, with every ledger term (tests/ledger_drift.rs).
# Usage: scripts/ledger-drift.sh out/paper-run1/final.h5
set -euo pipefail
cd "$(dirname "$0")/.."
DEMBREAK_DRIFT_CHECKPOINT="$(realpath "$1")" cargo test --release --test ledger_drift -- --ignored --nocapture
