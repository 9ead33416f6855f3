#!/usr/bin/env bash
# A real single-node Slurm (Debian's slurm-wlm + munge, configured under a
# temporary directory, on loopback ports of its own) builds a model through
# deploy/slurm/submit.sh in 4 shards plus the dependent merge job; the result
# must be byte for byte the one-process build. docs/sharding.md.
#
#   tests/slurm/slurm_test.sh LFBUILD SOURCE_DIR
#
# Exit 77 (ctest: skipped) with the reason when Slurm cannot start here: not
# root, a missing program (named), or the daemons not coming up (their log
# tail is printed).
set -uo pipefail
lfbuild=${1:?LFBUILD}
src=${2:?SOURCE_DIR}
skip() { echo "SKIP: $*"; exit 77; }
fail() { echo "FAIL: $*"; exit 1; }

[[ $(id -u) -eq 0 ]] || skip "needs root (slurmd starts job steps as the submitting user and needs its spool and cgroup rights)"
for p in munged mungekey slurmctld slurmd sbatch squeue sinfo scontrol python3; do
  command -v "$p" >/dev/null || skip "$p not found (deploy/install-deps.sh installs slurm-wlm and munge)"
done

T=$(mktemp -d /tmp/lf-slurm.XXXXXX)
chmod 755 "$T"
pids=()
cleanup() {
  for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null; done
  for pid in "${pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null
  done
  rm -rf "$T"
}
trap cleanup EXIT

# munge: a key of our own and a socket in $T.
mkdir -p "$T/munge" && chmod 711 "$T/munge"
mungekey --create --keyfile="$T/munge/munge.key" >/dev/null 2>&1 || skip "mungekey could not create a key"
munged --force --foreground --key-file="$T/munge/munge.key" --socket="$T/munge/munge.sock" \
  --pid-file="$T/munge/munged.pid" --log-file="$T/munge/munged.log" --seed-file="$T/munge/munged.seed" \
  >"$T/munge/munged.out" 2>&1 &
pids+=($!)
for _ in $(seq 50); do [[ -S $T/munge/munge.sock ]] && break; sleep 0.1; done
[[ -S $T/munge/munge.sock ]] || { tail -5 "$T/munge/munged.log"; skip "munged did not start"; }

read -r ctl_port node_port < <(python3 -c '
import socket
s = [socket.socket() for _ in range(2)]
for x in s: x.bind(("127.0.0.1", 0))
print(*[x.getsockname()[1] for x in s])')
host=$(hostname -s)
cpus=$(nproc)
mkdir -p "$T/state" "$T/spool" "$T/work"
cat > "$T/slurm.conf" <<CONF
ClusterName=lftest$$
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctl_port
SlurmdPort=$node_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$T/munge/munge.sock
CredType=cred/munge
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool/%n
SlurmctldPidFile=$T/slurmctld.pid
SlurmdPidFile=$T/slurmd.pid
SlurmctldLogFile=$T/slurmctld.log
SlurmdLogFile=$T/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SwitchType=switch/none
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MinJobAge=600
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=lf Nodes=$host Default=YES MaxTime=INFINITE State=UP OverSubscribe=YES
CONF
export SLURM_CONF=$T/slurm.conf
slurmctld -D -i -f "$SLURM_CONF" >"$T/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" -N "$host" >"$T/slurmd.out" 2>&1 &
pids+=($!)
up=
for _ in $(seq 150); do
  state=$(sinfo -h -n "$host" -o %t 2>/dev/null)
  [[ $state == idle* || $state == mix* ]] && { up=1; break; }
  sleep 0.2
done
if [[ -z $up ]]; then
  echo "--- slurmctld"; tail -8 "$T/slurmctld.log" "$T/slurmctld.out" 2>/dev/null
  echo "--- slurmd"; tail -8 "$T/slurmd.log" "$T/slurmd.out" 2>/dev/null
  skip "slurmctld/slurmd did not bring the node up within 30 s (node state '${state:-none}')"
fi
echo "slurm: node $host up ($cpus CPUs, ports $ctl_port/$node_port)"

flags=(2sp --scene spheres --max-level 1 --rays-per-pair 8 --codebook 64)
out=$T/work/model.lfm
read -r array merge < <("$src/deploy/slurm/submit.sh" -n 4 -c 1 -t 2 -b "$lfbuild" -o "$out" -p "$T/work/parts" \
                          "${flags[@]}") || fail "submit.sh failed"
[[ -n ${merge:-} ]] || fail "submit.sh printed no job ids"
echo "slurm: shard array $array, merge $merge (afterok:$array)"
dep=$(scontrol show job "$merge" | grep -o 'Dependency=[^ ]*')
[[ $dep == *afterok:${array}* ]] || fail "merge job's dependency is '$dep', not afterok:$array"
state=
for _ in $(seq 600); do
  state=$(scontrol show job "$merge" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | cut -d= -f2)
  [[ $state == COMPLETED || $state == FAILED || $state == CANCELLED || $state == TIMEOUT ]] && break
  sleep 0.2
done
for i in 0 1 2 3; do
  s=$(scontrol show job "${array}_$i" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | cut -d= -f2)
  [[ $s == COMPLETED ]] || { cat "$T/work/parts/shard-$i.log"; fail "shard $i ended $s"; }
done
[[ $state == COMPLETED ]] || { cat "$T/work/parts/merge.log"; fail "merge job ended '${state:-unknown}'"; }
[[ -f $out ]] || fail "merge job completed but $out is missing"

# The one-process build of the same flags, to the same path (the 2SP header records it).
mv "$out" "$T/work/slurm.lfm"
"$lfbuild" "${flags[@]}" --threads 2 --quiet -o "$out" || fail "one-process build failed"
cmp "$out" "$T/work/slurm.lfm" || fail "the Slurm build differs from the one-process build"
echo "PASS: 4 Slurm shards + merge == one-process build ($(stat -c %s "$out") bytes)"
