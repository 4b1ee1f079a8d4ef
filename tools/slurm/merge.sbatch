#!/usr/bin/env bash
# Joins the N shard folders OUT/shard-0 … OUT/shard-(N-1) of a sweep into OUT/merged (replacing
# an earlier merge there). Submitted by tools/slurm/submit after the array
# (--dependency=afterok:<array job>):
#
#   sbatch merge.sbatch N OUT
#
#SBATCH --job-name=dexplore-merge
set -euo pipefail
if [ $# -ne 2 ]; then
  echo "merge.sbatch: usage: N OUT" >&2
  exit 2
fi
shards=$1 out=$2
dexplore=${DEXPLORE:-dexplore}
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
folders=()
for ((i = 0; i < shards; i++)); do folders+=("$out/shard-$i"); done
exec "$dexplore" merge --force --out "$out/merged" "${folders[@]}"
