#!/usr/bin/env bash
# The merge of a sharded lfbuild (docs/sharding.md), submitted by submit.sh
# with --dependency=afterok on the shard array, so it runs only when every
# shard succeeded:
#   sbatch --dependency=afterok:ARRAY_JOB lfbuild-merge.sbatch LFBUILD PARTS_DIR N OUT [THREADS]
# The merge refuses a missing, repeated or foreign part and writes OUT atomically.
#SBATCH --job-name=lfbuild-merge
#SBATCH --ntasks=1
set -euo pipefail
if [[ $# -lt 4 ]]; then
  echo "usage: sbatch $0 LFBUILD PARTS_DIR N OUT [THREADS]" >&2
  exit 2
fi
lfbuild=$1 parts=$2 n=$3 out=$4 threads=${5:-0}
files=()
for ((i = 0; i < n; ++i)); do files+=("$parts/part-$i.lfp"); done
exec "$lfbuild" merge "${files[@]}" --threads "$threads" --quiet --json -o "$out"
