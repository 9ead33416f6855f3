#!/usr/bin/env bash
# Submits a sharded lfbuild to Slurm: a job array of N shards and a merge job
# that depends on all of them (afterok). Prints "ARRAY_JOB_ID MERGE_JOB_ID".
#
#   deploy/slurm/submit.sh -n 16 -o /shared/models/dragon.lfm -p /shared/parts/dragon \
#       [-b /usr/bin/lfbuild] [-c CPUS_PER_SHARD] [-t MERGE_THREADS] [-- SBATCH_OPTS...] \
#       2sp --scene /shared/meshes/dragon.ply --max-level 5
#
# Everything after the options is the build: the same words 'lfbuild' takes
# for a one-process build, without -o (the merged file is byte for byte that
# build's with the same --threads as -t; docs/sharding.md). PARTS_DIR and the
# output's directory must be on storage every node sees. Slurm's own options
# (partition, account, time) go after '--' or in SBATCH_* environment variables.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
n= out= parts= lfbuild=lfbuild cpus= threads=0
sbatch_opts=()
usage() { sed -n '2,14p' "$0" >&2; exit 2; }
while [[ $# -gt 0 ]]; do
  case $1 in
    -n) n=$2; shift 2 ;;
    -o) out=$2; shift 2 ;;
    -p) parts=$2; shift 2 ;;
    -b) lfbuild=$2; shift 2 ;;
    -c) cpus=$2; shift 2 ;;
    -t) threads=$2; shift 2 ;;
    --) shift; while [[ $# -gt 0 && $1 != 2sp && $1 != spp ]]; do sbatch_opts+=("$1"); shift; done ;;
    2sp|spp) break ;;
    -h|--help) usage ;;
    *) echo "submit.sh: unknown option '$1'" >&2; usage ;;
  esac
done
[[ -n $n && -n $out && -n $parts && $# -gt 0 ]] || usage
[[ $n =~ ^[1-9][0-9]*$ ]] || { echo "submit.sh: -n must be a positive number, not '$n'" >&2; exit 2; }
command -v sbatch >/dev/null || { echo "submit.sh: sbatch not found (Slurm client)" >&2; exit 1; }
lfbuild=$(command -v "$lfbuild" || true)
[[ -x $lfbuild ]] || { echo "submit.sh: lfbuild not found (-b PATH)" >&2; exit 1; }
mkdir -p "$parts"
parts=$(cd "$parts" && pwd)
case $out in /*) ;; *) out=$PWD/$out ;; esac
cpu_opt=()
[[ -n $cpus ]] && cpu_opt=(--cpus-per-task="$cpus")
array=$(sbatch --parsable "${sbatch_opts[@]}" "${cpu_opt[@]}" --array=0-$((n - 1)) \
          --output="$parts/shard-%a.log" "$here/lfbuild-shard.sbatch" "$lfbuild" "$parts" "$n" "$@")
array=${array%%;*}
merge=$(sbatch --parsable "${sbatch_opts[@]}" --dependency=afterok:"$array" --kill-on-invalid-dep=yes \
          --output="$parts/merge.log" "$here/lfbuild-merge.sbatch" "$lfbuild" "$parts" "$n" "$out" "$threads")
merge=${merge%%;*}
echo "$array $merge"
