#!/usr/bin/env bash
# Sharded vs one-process build, side by side in one run (docs/sharding.md):
# the one-process build (--threads T), then N shards run P at a time with
# --threads T/P each and the merge (--threads T); checks the bytes are equal
# and prints one JSON line per build with wall and CPU seconds.
#
#   tools/eval/shard-bench.sh build/server/lfbuild N P T 2sp|spp FLAGS...
set -euo pipefail
lfbuild=$1 n=$2 par=$3 threads=$4
shift 4
w=$(mktemp -d /tmp/lf-shard-bench.XXXXXX)
trap 'rm -rf "$w"' EXIT
per=$(( threads / par > 0 ? threads / par : 1 ))
now() { date +%s.%N; }
cpu() { awk '{print $14 + $15 + $16 + $17}' /proc/$$/stat; }  # self + waited-for children, clock ticks
hz=$(getconf CLK_TCK)
echo "{\"uptime\": \"$(uptime | sed 's/^ *//')\"}"
t0=$(now); c0=$(cpu)
"$lfbuild" "$@" --threads "$threads" --quiet -o "$w/m.lfm"
t1=$(now); c1=$(cpu)
mv "$w/m.lfm" "$w/one.lfm"
echo "{\"build\": \"one process\", \"threads\": $threads, \"wall_s\": $(echo "$t1 - $t0" | bc), \"cpu_s\": $(echo "($c1 - $c0) / $hz" | bc -l | cut -c1-6)}"
t2=$(now); c2=$(cpu)
for ((i = 0; i < n; ++i)); do
  "$lfbuild" "$@" --threads "$per" --quiet --shard "$i/$n" -o "$w/part-$i.lfp" &
  if (( (i + 1) % par == 0 )); then wait; fi
done
wait
t3=$(now); c3=$(cpu)
parts=()
for ((i = 0; i < n; ++i)); do parts+=("$w/part-$i.lfp"); done
"$lfbuild" merge "${parts[@]}" --threads "$threads" --quiet -o "$w/m.lfm"
t4=$(now); c4=$(cpu)
bytes=$(cat "$w"/part-*.lfp | wc -c)
echo "{\"build\": \"$n shards, $par at a time, --threads $per\", \"wall_s\": $(echo "$t3 - $t2" | bc), \"cpu_s\": $(echo "($c3 - $c2) / $hz" | bc -l | cut -c1-6), \"part_bytes\": $bytes}"
echo "{\"build\": \"merge\", \"threads\": $threads, \"wall_s\": $(echo "$t4 - $t3" | bc), \"cpu_s\": $(echo "($c4 - $c3) / $hz" | bc -l | cut -c1-6), \"model_bytes\": $(stat -c %s "$w/m.lfm")}"
cmp "$w/one.lfm" "$w/m.lfm" && echo '{"identical": true}'
