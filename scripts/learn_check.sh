#!/usr/bin/env bash
# Does learning work? Trains TD3 (corrected preset) for a bounded number of episodes and
# checks that its deterministic evaluation return rises well above the untrained policy's.
#   bash scripts/learn_check.sh [EPISODES (default 150)] [MARGIN (default 40)]
# Takes about 5 to 15 minutes on 2 cores. Not part of CI.
set -euo pipefail
cd "$(dirname "$0")/.."
EPISODES=${1:-150}
MARGIN=${2:-40}
cargo build --release --quiet
W=target/release/walker
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The untrained policy: one episode with learning disabled, so no update ever runs.
$W train td3 --preset corrected --episodes 1 --seed 7 --quiet --out "$work/untrained" --set learning_starts=100000
before=$($W eval --checkpoint "$work/untrained" --episodes 10 --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["mean"])')
$W train td3 --preset corrected --episodes "$EPISODES" --seed 7 --quiet --out "$work/trained" --set stop_mean_return=0
after=$($W eval --checkpoint "$work/trained" --episodes 10 --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["mean"])')
steps=$(tail -n 1 "$work/trained/metrics.csv" | cut -d, -f2)
echo "learn_check: untrained eval return $before; after $EPISODES episodes ($steps env steps): $after"
python3 - "$before" "$after" "$MARGIN" <<'PY'
import sys
before, after, margin = map(float, sys.argv[1:])
if after < before + margin:
    sys.exit(f"learn_check: FAILED: {after:.1} is not {margin:.0} above the untrained {before:.1}")
print(f"learn_check: ok ({after - before:+.1f})")
PY
