#!/bin/bash
#SBATCH --job-name=walker-compare
#SBATCH --array=0-9%2
#SBATCH --cpus-per-task=1
#SBATCH --time=24:00:00
#SBATCH --output=/opt/walker-study/runs/compare-thesis-5seeds/slurm/logs/%A_%a.out
#SBATCH --open-mode=append
#SBATCH --signal=B:USR1@120
#SBATCH --requeue

# Written by walker compare --engine slurm. Task k trains the runs of line k of runs.tsv in
# order, each with `walker train --resume`, which continues from its checkpoint when there
# is one (a requeued task starts again here). SIGUSR1 is Slurm's warning before the time
# limit: walker is asked to stop (it finishes its episode and checkpoints) and the task is
# requeued. SIGTERM (scancel, preemption, a requeue from outside) reaches walker from Slurm
# itself, which checkpoints the same way; Slurm decides what happens to the task.
set -uo pipefail
WALKER='/opt/walker-study/walker-4e4c0a78b364'
DIR='/opt/walker-study/runs/compare-thesis-5seeds'
chain=$(awk -F'\t' -v k="$SLURM_ARRAY_TASK_ID" 'NR > 1 && $1 == k {print $4}' "$DIR/slurm/runs.tsv")
if [ -z "$chain" ]; then
  echo "walker: no line for task $SLURM_ARRAY_TASK_ID in $DIR/slurm/runs.tsv" >&2
  exit 2
fi
warned=0
terminated=0
child=
trap 'warned=1; [ -n "$child" ] && kill -TERM "$child" 2>/dev/null' USR1
trap 'terminated=1' TERM
for step in ${chain//,/ }; do
  [ "$warned" -eq 1 ] || [ "$terminated" -eq 1 ] && break
  run="${step%:*}"
  episodes="${step##*:}"
  echo "walker: task $SLURM_ARRAY_TASK_ID (job $SLURM_JOB_ID): $run, $episodes episodes"
  "$WALKER" train --quiet --episodes "$episodes" --resume "$DIR/$run" &
  child=$!
  # A warning that came between two runs.
  [ "$warned" -eq 1 ] && kill -TERM "$child" 2>/dev/null
  # A trapped signal ends `wait` early: wait again until walker has checkpointed and exited.
  wait "$child"
  code=$?
  while kill -0 "$child" 2>/dev/null; do
    wait "$child"
    code=$?
  done
  child=
  [ "$warned" -eq 1 ] || [ "$terminated" -eq 1 ] && break
  if [ "$code" -ne 0 ]; then
    echo "walker: $run failed with exit code $code" >&2
    exit "$code"
  fi
done
if [ "$warned" -eq 1 ]; then
  echo "walker: warned before the time limit; checkpoint saved; requeueing ${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}"
  scontrol requeue "${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}"
  exit 0
fi
if [ "$terminated" -eq 1 ]; then
  echo "walker: terminated; checkpoint saved"
  exit 143
fi
