#!/usr/bin/env bash
# One sweep spread over a Slurm job array: each array task runs one shard.
#
#   sbatch --array=0-99 deploy/slurm/sweep.sbatch scenes/sweeps/mismatch-monte-carlo.ron results/mc
#
# Task I of N writes results/mc/shard-I/; when all are done,
#   cubli merge results/mc/shard-* --out results/mc/all
# joins them (and refuses a missing or doubled trial). The first task to start records the
# array (first index, step, size) in results/mc/array, so a task cut short keeps its shard
# whether it is requeued (scontrol requeue JOB_I) or submitted again alone with the same
# arguments (sbatch --array=I deploy/slurm/sweep.sbatch SWEEP OUT): --resume then continues it.
# The nodes need only the light build (cargo build --release --no-default-features: no viewer).
# Runs on any bash from 4.0 (no empty arrays under set -u).
#SBATCH --job-name=cubli-sweep
#SBATCH --cpus-per-task=2
#SBATCH --time=01:00:00
#SBATCH --output=cubli-sweep-%A_%a.log
set -euo pipefail
SWEEP=${1:?usage: sweep.sbatch SWEEP.ron OUT_DIR}
OUT=${2:?usage: sweep.sbatch SWEEP.ron OUT_DIR}
# The command that runs cubli: a path, or words such as "apptainer exec cubli.sif cubli".
read -r -a CUBLI <<< "${CUBLI:-cubli}"
INDEX=${SLURM_ARRAY_TASK_ID:?not inside a Slurm job array (SLURM_ARRAY_TASK_ID is unset)}
MIN=${SLURM_ARRAY_TASK_MIN:-0}
STEP=${SLURM_ARRAY_TASK_STEP:-1}
COUNT=${SLURM_ARRAY_TASK_COUNT:-$(( (${SLURM_ARRAY_TASK_MAX:?} - MIN) / STEP + 1 ))}
mkdir -p "$OUT"
# Written whole under a temporary name and linked into place: the first task's record wins,
# and no task ever reads a half-written one.
ARRAY="$OUT/array"
if [ ! -f "$ARRAY" ]; then
    echo "$MIN $STEP $COUNT" > "$ARRAY.$$"
    ln "$ARRAY.$$" "$ARRAY" 2>/dev/null || true
    rm -f "$ARRAY.$$"
fi
read -r MIN STEP COUNT < "$ARRAY"
SHARD=$(( (INDEX - MIN) / STEP ))
if [ $(( (INDEX - MIN) % STEP )) -ne 0 ] || [ "$SHARD" -lt 0 ] || [ "$SHARD" -ge "$COUNT" ]; then
    echo "array index $INDEX is not in the array recorded in $ARRAY (first $MIN, step $STEP, $COUNT tasks)" >&2
    exit 2
fi
DIR="$OUT/shard-$SHARD"
if [ -f "$DIR/trials.csv" ] || [ -f "$DIR/sweep.json" ]; then set -- --resume; else set --; fi
exec "${CUBLI[@]}" sweep "$SWEEP" --shard "$SHARD/$COUNT" --jobs "${SLURM_CPUS_PER_TASK:-1}" \
    --out "$DIR" "$@"
