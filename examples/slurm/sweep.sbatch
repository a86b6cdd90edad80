#!/bin/bash
# A sweep sharded over a Slurm array, merged by a job that waits for it.
#
#   bash examples/slurm/sweep.sbatch     # from the repository's root: submits
#                                        # the array, and the merge after it
#   sbatch examples/slurm/sweep.sbatch   # the array alone; merge later with
#   bash examples/slurm/sweep.sbatch --merge
#
# `stickslip` must be on the PATH of the compute nodes (cargo install --path .).
# Each array task runs one interleaved slice of the grid (`--shard K/N`,
# K from 1) on the cores Slurm gives it, writing shard-K.csv row by row; a
# task that is killed (time limit, preemption) keeps its finished rows, and
# `--resume` (below) makes a requeued task run only the missing ones. The
# merge job checks that every row of the grid is there exactly once and
# writes all.csv in grid order, byte for byte what one unsharded sweep
# would have written.
#
#SBATCH --job-name=stickslip-sweep
#SBATCH --array=1-8
#SBATCH --cpus-per-task=4
#SBATCH --time=01:00:00
#SBATCH --requeue
#SBATCH --output=logs/%x-%A_%a.out

set -euo pipefail

N=8                                   # shards: keep equal to the --array size
OUT=results                           # where shard-K.csv and all.csv go
# The sweep's grid, given alike to every shard and to the merge (merge needs
# it to know the grid's order and what is missing).
GRID=(--param masses.m1=2e-3:16e-3:29 --param model=rigid,compliant
      --directions forward,backward)
# Settings of every point; the merge does not need them.
SETTINGS=(fixtures/prototype.json --set drive.cycles=2000)

mkdir -p "$OUT" logs

if [[ "${1:-}" == "--merge" ]]; then
    # The merge step: run by the dependent job submitted below.
    files=()
    for k in $(seq 1 "$N"); do files+=("$OUT/shard-$k.csv"); done
    exec stickslip merge "${files[@]}" "${GRID[@]}" --out "$OUT/all.csv"
fi

if [[ -z "${SLURM_ARRAY_TASK_ID:-}" ]]; then
    # Submitted by hand (not yet an array task): submit the array, then the
    # merge to run once every task has succeeded (afterok).
    array=$(sbatch --parsable "$0")
    sbatch --dependency=afterok:"$array" --job-name=stickslip-merge \
        --ntasks=1 --cpus-per-task=1 --time=00:10:00 \
        --output=logs/%x-%j.out --wrap "bash $0 --merge"
    exit 0
fi

# One array task: its slice, on its cores. --resume continues a requeued
# task's file (and starts a new one when there is none).
stickslip sweep "${SETTINGS[@]}" "${GRID[@]}" \
    --shard "${SLURM_ARRAY_TASK_ID}/${N}" \
    --jobs "${SLURM_CPUS_PER_TASK:-1}" --quiet --resume \
    --out "$OUT/shard-${SLURM_ARRAY_TASK_ID}.csv"
