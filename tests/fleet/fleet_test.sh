#!/usr/bin/env bash
# A serving fleet on loopback (issue 13; docs/fleet.md): three lfserve sharing
# one models directory behind Debian's HAProxy (deploy/haproxy/run.sh), 200
# lfload clients through it.
#  1. kill -9 one lfserve mid-stream: every client completes, no chunk twice
#     per stream, every chunk byte-identical to the model file (--verify-dir).
#  2. SIGTERM another (it drains: /ready answers 503, then it shuts down):
#     zero errors again.
#
#   tests/fleet/fleet_test.sh LFBUILD LFSERVE LFLOAD SOURCE_DIR [OUT_DIR]
#
# HAProxy missing is a failure, not a skip (CI installs it from
# deploy/install-deps.sh). With OUT_DIR the two lfload reports are kept there.
set -uo pipefail
lfbuild=${1:?LFBUILD} lfserve=${2:?LFSERVE} lfload=${3:?LFLOAD} src=${4:?SOURCE_DIR} out=${5:-}
here=$(cd "$(dirname "$0")" && pwd)  # check_lfload.py
fail() { echo "FAIL: $*"; exit 1; }
command -v haproxy >/dev/null || fail "haproxy not found: deploy/install-deps.sh installs it (apt-get install haproxy)"
command -v python3 >/dev/null || fail "python3 not found"
CLIENTS=${LF_FLEET_CLIENTS:-200}

T=$(mktemp -d /tmp/lf-fleet.XXXXXX)
pids=()
cleanup() {
  [[ $BASHPID == "$$" ]] || return 0  # not in a command substitution's subshell
  for pid in "${pids[@]}"; do kill -9 "$pid" 2>/dev/null; done
  wait 2>/dev/null
  rm -rf "$T"
}
trap cleanup EXIT

mkdir -p "$T/models"
"$lfbuild" spp --scene cube --level 3 --resolution 32 -o "$T/models/cube.lfm" --quiet >/dev/null \
  || fail "lfbuild could not build the test model"
chunks=1280

# Three lfserve, one models directory; ports of their own choosing.
addr=() metrics=() spid=()
for i in 0 1 2; do
  "$lfserve" --listen 127.0.0.1:0 --metrics-listen 127.0.0.1:0 --models "$T/models" --drain-ms 1000 \
    --socket-send-buffer-bytes 16384 --max-clients 2000 --max-connections-per-address 2000 --log-level warn \
    >"$T/lfserve$i.out" 2>"$T/lfserve$i.err" &
  spid[$i]=$!
  pids+=($!)
done
for i in 0 1 2; do
  for _ in $(seq 100); do grep -q '^listening on ' "$T/lfserve$i.out" && break; sleep 0.05; done
  addr[$i]=$(sed -n 's/^listening on //p' "$T/lfserve$i.out")
  metrics[$i]=$(sed -n 's/^metrics on //p' "$T/lfserve$i.out")
  [[ -n ${addr[$i]} && -n ${metrics[$i]} ]] || { cat "$T/lfserve$i.err"; fail "lfserve $i did not start"; }
done

port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
front=127.0.0.1:$port
"$src/deploy/haproxy/run.sh" --listen "$front" --dir "$T/haproxy" --socket-buffer 16384 \
  --server "${addr[0]},${metrics[0]}" --server "${addr[1]},${metrics[1]}" --server "${addr[2]},${metrics[2]}" \
  >"$T/haproxy.out" 2>"$T/haproxy.err" &
pids+=($!)

# HAProxy's view of each server: "lfserve1 UP ..." from `show stat`.
hstat() {
  python3 - "$T/haproxy/haproxy.sock" <<'PY'
import socket, sys
s = socket.socket(socket.AF_UNIX)
s.settimeout(3)
s.connect(sys.argv[1]); s.sendall(b"show stat\n")
d = b""
while True:
    b = s.recv(65536)
    if not b: break
    d += b
for line in d.decode().splitlines():
    f = line.split(",")
    if len(f) > 17 and f[1].startswith("lfserve"):
        print(f[1], f[17], "current=" + f[4], "sessions=" + f[7])
PY
}
up_count() { hstat 2>/dev/null | grep -c ' UP '; }
for _ in $(seq 100); do [[ $(up_count) == 3 ]] && break; sleep 0.1; done
[[ $(up_count) == 3 ]] || { hstat; cat "$T/haproxy.err"; fail "HAProxy did not see 3 healthy lfserve"; }

# One run of lfload through HAProxy; FAULT runs meanwhile.
run_load() {  # NAME FAULT...
  local name=$1; shift
  local t0=$(date +%s.%N)
  "$lfload" --connect "$front" --model cube --clients "$CLIENTS" --ramp-up 1 --duration 60 --threads 2 \
    --receive-buffer-bytes 16384 --decode --verify-dir "$T/models" --json >"$T/$name.json" 2>"$T/$name.err" &
  local lp=$!
  pids+=($lp)
  "$@"
  wait $lp
  local rc=$?
  local t1=$(date +%s.%N)
  [[ -n $out ]] && mkdir -p "$out" && cp "$T/$name.json" "$out/$name.json"
  "$here/check_lfload.py" "$T/$name.json" "$name" "$CLIENTS" "$chunks" "$rc" "$(echo "$t1 - $t0" | bc)" \
    || { cat "$T/$name.err"; fail "$name: see above"; }
}

# SIGTERM (below): the second lfserve once HAProxy has 5 or more client
# sessions on it; it drains for 1 s (--drain-ms) and then shuts down.
# kill -9 the first lfserve once HAProxy has 5 or more client sessions open
# on it: "mid-stream".
# (lfserve itself may have handed a whole stream to the kernel and HAProxy by
# then: those clients still get every byte and need no reconnect; the others
# reconnect and resume.)
kill9() {
  for _ in $(seq 100); do
    hstat > "$T/at-kill"
    grep -E '^lfserve1 UP current=([5-9]|[1-9][0-9])' "$T/at-kill" >/dev/null && break
  done
  kill -9 "${spid[0]}"
  echo "kill -9 of lfserve1; HAProxy then: $(tr '\n' ';' < "$T/at-kill")"
}
run_load kill9 kill9
grep -E '^lfserve1 UP current=[1-9]' "$T/at-kill" >/dev/null || fail "lfserve1 had no client sessions when it was killed"
hstat | grep '^lfserve1 DOWN' >/dev/null || { hstat; fail "HAProxy does not show the killed lfserve DOWN"; }

drain() {
  for _ in $(seq 100); do
    hstat > "$T/at-term"
    grep -E '^lfserve2 UP current=([5-9]|[1-9][0-9])' "$T/at-term" >/dev/null && break
  done
  kill -TERM "${spid[1]}"
  echo "SIGTERM to lfserve2; HAProxy then: $(tr '\n' ';' < "$T/at-term")"
  # While it drains its /ready is 503 and HAProxy takes it out.
  for _ in $(seq 20); do hstat | grep '^lfserve2 DOWN' >/dev/null && break; sleep 0.05; done
}
run_load drain drain
grep -E '^lfserve2 UP current=[1-9]' "$T/at-term" >/dev/null || fail "lfserve2 had no client sessions when it got SIGTERM"
hstat | grep '^lfserve2 DOWN' >/dev/null || { hstat; fail "HAProxy did not take the draining lfserve out"; }
for _ in $(seq 150); do kill -0 "${spid[1]}" 2>/dev/null || break; sleep 0.1; done
kill -0 "${spid[1]}" 2>/dev/null && fail "the drained lfserve did not exit within 15 s of the drain"
wait "${spid[1]}"
rc=$?
[[ $rc == 0 ]] || fail "the drained lfserve exited with $rc"
echo "ok: $CLIENTS clients through HAProxy completed with one lfserve killed (kill -9) and one drained (SIGTERM)"
