#!/usr/bin/env bash
# Copies a finished comparison into scripts/results/ for the README: its report, summary,
# curves, GIFs and plan, each run's config, CSVs, solved tests and actors (the final one from
# its checkpoint, and the best evaluation's where kept), and a Slurm comparison's script and
# plan. Never the replay buffers, optimizer states or logs.
#
#   bash scripts/publish_results.sh runs/compare-corrected scripts/results/compare-corrected
set -euo pipefail
src="${1:?usage: publish_results.sh COMPARISON_DIR DEST_DIR}"
dest="${2:?usage: publish_results.sh COMPARISON_DIR DEST_DIR}"
[ -f "$src/report.md" ] || { echo "publish_results.sh: $src has no report.md (not finished?)" >&2; exit 2; }
[ -e "$dest" ] && { echo "publish_results.sh: $dest exists; remove it first" >&2; exit 2; }
mkdir -p "$dest"
for f in report.md summary.json curves.png curves.svg compare.toml "$src"/walk-*.gif; do
  f="$(basename "$f")"
  [ -f "$src/$f" ] && cp "$src/$f" "$dest/$f"
done
if [ -d "$src/slurm" ]; then
  mkdir -p "$dest/slurm"
  for f in array.sbatch runs.tsv jobs.tsv; do
    [ -f "$src/slurm/$f" ] && cp "$src/slurm/$f" "$dest/slurm/$f"
  done
fi
for run in "$src"/*/; do
  run="${run%/}"
  name="$(basename "$run")"
  [ -f "$run/config.toml" ] || continue
  mkdir -p "$dest/$name"
  for f in config.toml metrics.csv timing.csv eval.csv solved.json solved-best.json best-actor.safetensors; do
    [ -f "$run/$f" ] && cp "$run/$f" "$dest/$name/$f"
  done
  # The final actor: from the checkpoint, or beside the CSVs for a run reused from a published copy.
  if [ -f "$run/checkpoint/actor.safetensors" ]; then
    cp "$run/checkpoint/actor.safetensors" "$dest/$name/actor.safetensors"
  elif [ -f "$run/actor.safetensors" ]; then
    cp "$run/actor.safetensors" "$dest/$name/actor.safetensors"
  fi
done
echo "published $src to $dest ($(du -sh "$dest" | cut -f1))"
