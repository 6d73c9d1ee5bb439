#!/usr/bin/env bash
# A sweep on Slurm: one shard per array task, then a merge job that waits for all of them.
#
#   sweeps/slurm/array.sh --submit N SWEEP.toml OUT   # submits the array (1-N) and the merge
#   sbatch --array=1-N sweeps/slurm/array.sh SWEEP.toml OUT   # the array alone
#
# Task K of N flies `swarm sweep SWEEP.toml --shard K/N` into OUT/shard-K-of-N (a rerun of a
# task resumes its folder); the merge job writes OUT/merged (results.csv, losses.csv,
# summary.md, plots) and exits 3 if a case is missing. SWARM names the binary (default:
# `swarm` on PATH; give an absolute path on a cluster). Logs: one plain line per case.
#SBATCH --job-name=swarm-sweep
#SBATCH --cpus-per-task=4
#SBATCH --time=04:00:00
#SBATCH --output=%x-%A_%a.log
set -euo pipefail

swarm=${SWARM:-swarm}

if [ "${1:-}" = "--submit" ]; then
    [ $# -eq 4 ] || { echo "usage: $0 --submit N SWEEP.toml OUT" >&2; exit 2; }
    n=$2 file=$3 out=$4
    mkdir -p "$out"
    job=$(sbatch --parsable --array="1-$n" --export=ALL "$0" "$file" "$out")
    shards=()
    for k in $(seq 1 "$n"); do shards+=("$out/shard-$k-of-$n"); done
    # afterany: the merge also runs when a task failed, and reports its missing cases.
    sbatch --parsable --dependency="afterany:${job%%;*}" --job-name=swarm-sweep-merge \
        --output="$out/merge-%j.log" --export=ALL \
        --wrap "$(printf '%q ' "$swarm" sweep merge "$out/merged" "${shards[@]}")"
    exit 0
fi

[ $# -eq 2 ] || { echo "usage: sbatch --array=1-N $0 SWEEP.toml OUT" >&2; exit 2; }
file=$1 out=$2
: "${SLURM_ARRAY_TASK_ID:?not a Slurm array task: submit with sbatch --array=1-N}"
: "${SLURM_ARRAY_TASK_COUNT:?not a Slurm array task: submit with sbatch --array=1-N}"
# Task ids may start elsewhere than 1 (--array=0-3): K counts from the array's first id.
k=$((SLURM_ARRAY_TASK_ID - ${SLURM_ARRAY_TASK_MIN:-1} + 1))
n=$SLURM_ARRAY_TASK_COUNT
exec "$swarm" sweep "$file" --shard "$k/$n" --out "$out/shard-$k-of-$n" \
    --jobs "${SLURM_CPUS_PER_TASK:-1}"
