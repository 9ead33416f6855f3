#!/usr/bin/env bash
# One shard of a sharded lfbuild, as a Slurm job-array task (docs/sharding.md).
# Submitted by submit.sh:
#   sbatch --array=0-$((N-1)) lfbuild-shard.sbatch LFBUILD PARTS_DIR N 2sp|spp FLAGS...
# Task I writes PARTS_DIR/part-I.lfp (atomically: a failed task leaves no part).
#SBATCH --job-name=lfbuild-shard
#SBATCH --ntasks=1
set -euo pipefail
if [[ $# -lt 5 ]]; then
  echo "usage: sbatch --array=0-N-1 $0 LFBUILD PARTS_DIR N 2sp|spp FLAGS..." >&2
  exit 2
fi
lfbuild=$1 parts=$2 n=$3
shift 3
i=${SLURM_ARRAY_TASK_ID:?"not a job-array task (sbatch --array)"}
threads=${SLURM_CPUS_PER_TASK:-0}
exec "$lfbuild" "$@" --threads "$threads" --quiet --json --shard "$i/$n" -o "$parts/part-$i.lfp"
