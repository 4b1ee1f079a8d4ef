#!/usr/bin/env bash
# One shard of a dexplore weight sweep per Slurm array task: task i solves shard i/N into
# OUT/shard-i with --resume, so a requeued or resubmitted task continues where it was stopped.
# Submitted by tools/slurm/submit (which sets the array, the log files and DEXPLORE):
#
#   sbatch --array=0-(N-1) sweep-array.sbatch SCENARIO GRID N OUT [sweep options, e.g. --gpu-seeds]
#
#SBATCH --job-name=dexplore-sweep
#SBATCH --requeue
#SBATCH --open-mode=append
set -euo pipefail
if [ $# -lt 4 ]; then
  echo "sweep-array.sbatch: usage: SCENARIO GRID N OUT [sweep options]" >&2
  exit 2
fi
scenario=$1 grid=$2 shards=$3 out=$4
shift 4
: "${SLURM_ARRAY_TASK_ID:?sweep-array.sbatch runs as a Slurm array task (sbatch --array=...)}"
dexplore=${DEXPLORE:-dexplore}
# rayon uses the CPUs Slurm gave the task, not the node's.
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
i=$SLURM_ARRAY_TASK_ID
echo "shard $i/$shards of $scenario on $(hostname) with $RAYON_NUM_THREADS thread(s), $(date -u +%FT%TZ)"
exec "$dexplore" sweep --scenario "$scenario" --grid "$grid" --shard "$i/$shards" \
  --out "$out/shard-$i" --resume "$@"
