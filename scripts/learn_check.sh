#!/usr/bin/env bash
# Does learning work? Trains TD3 (corrected preset) for a bounded number of env steps and
# checks that its deterministic evaluation return rises well above the untrained policy's.
#   bash scripts/learn_check.sh [ENV_STEPS (default 200000)] [MARGIN (default 100)]
# About 20 minutes on this project's 2-core machine; not part of CI. Measured: untrained -93.4,
# best evaluation 210.2 (at 191,683 env steps).
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS=${1:-200000}
MARGIN=${2:-100}
cargo build --release --quiet
W=target/release/walker
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mean() { python3 -c 'import json,sys; print(json.load(sys.stdin)["mean"])'; }
# The untrained policy: one episode with learning held off, so no update ever runs.
$W train td3 --preset corrected --episodes 1 --quiet --out "$work/untrained" --set learning_starts=100000000
before=$($W eval --checkpoint "$work/untrained" --episodes 10 --json | mean)
# Evaluate every 10 episodes on the separately seeded evaluation env while training.
$W train td3 --preset corrected --episodes 100000 --max-env-steps "$STEPS" --eval-every 10 --eval-episodes 5 \
  --quiet --out "$work/trained" --set stop_mean_return=0
python3 - "$before" "$MARGIN" "$work/trained" <<'PY'
import csv, sys
before, margin, run = float(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
rows = list(csv.DictReader(open(f"{run}/eval.csv")))
best = max(rows, key=lambda r: float(r["mean"]))
steps = list(csv.DictReader(open(f"{run}/metrics.csv")))[-1]["env_steps"]
print(f"learn_check: untrained evaluation return {before:.1f}; after {steps} env steps the best of "
      f"{len(rows)} evaluations is {float(best['mean']):.1f} (episode {best['episode']}, {best['env_steps']} steps)")
if float(best["mean"]) < before + margin:
    sys.exit(f"learn_check: FAILED: not {margin:.0f} above the untrained policy")
print(f"learn_check: ok ({float(best['mean']) - before:+.1f})")
PY
