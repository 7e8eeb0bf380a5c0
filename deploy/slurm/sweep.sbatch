#!/usr/bin/env bash
# One sweep spread over a Slurm job array: each array task runs one shard.
#
#   sbatch --array=0-99 deploy/slurm/sweep.sbatch scenes/sweeps/mismatch-monte-carlo.ron results/mc
#
# Task I of N writes results/mc/shard-I/; when all are done,
#   cubli merge results/mc/shard-* --out results/mc/all
# joins them (and refuses a missing or doubled trial). A task that was cut short is re-run
# with the same array index: --resume skips the trials it finished.
#SBATCH --job-name=cubli-sweep
#SBATCH --cpus-per-task=2
#SBATCH --time=01:00:00
#SBATCH --output=cubli-sweep-%A_%a.log
set -euo pipefail
SWEEP=${1:?usage: sweep.sbatch SWEEP.ron OUT_DIR}
OUT=${2:?usage: sweep.sbatch SWEEP.ron OUT_DIR}
CUBLI=${CUBLI:-cubli}
INDEX=${SLURM_ARRAY_TASK_ID:?not inside a Slurm job array (SLURM_ARRAY_TASK_ID is unset)}
# The shard count: the array's size (indices from SLURM_ARRAY_TASK_MIN to _MAX, step 1).
COUNT=${SLURM_ARRAY_TASK_COUNT:-$(( ${SLURM_ARRAY_TASK_MAX:?} - ${SLURM_ARRAY_TASK_MIN:-0} + 1 ))}
SHARD=$(( INDEX - ${SLURM_ARRAY_TASK_MIN:-0} ))
DIR="$OUT/shard-$SHARD"
RESUME=()
if [ -f "$DIR/trials.csv" ] || [ -f "$DIR/sweep.json" ]; then RESUME=(--resume); fi
mkdir -p "$OUT"
exec "$CUBLI" sweep "$SWEEP" --shard "$SHARD/$COUNT" --jobs "${SLURM_CPUS_PER_TASK:-1}" \
    --out "$DIR" "${RESUME[@]}"
