#!/usr/bin/env bash
# Faults on a real link (issue 14; docs/hardening.md): lfserve in one network
# namespace, lfload in another, joined by a veth pair with addresses of the
# test's own, shaped by tc tbf. Mid-stream:
#  1. the link goes down for 3 s, then up again;
#  2. the link is shaped to 1 Mbit/s;
#  3. lfserve is killed (kill -9) and restarted on the same address;
#  4. the link is cut for good.
# After 1-3 every stream completes, every chunk byte-identical to the model file
# (--verify-dir), none twice per stream (lfload fails a stream that gets one
# twice). After 4 lfload gives up after its reconnect limit, exits non-zero and
# names the cause.
#
#   tests/fleet/link_fault_test.sh LFBUILD LFSERVE LFLOAD [LFVIEW]
#
# With LFVIEW, a headless lfview also streams through fault 1 and must complete.
# Exit 77 (ctest: skipped) with the reason when not root or without network
# namespaces, veth or tbf. LF_LINK_FAULT_TIMES=FILE appends one line per fault.
set -uo pipefail
lfbuild=${1:?LFBUILD} lfserve=${2:?LFSERVE} lfload=${3:?LFLOAD} lfview=${4:-}
here=$(cd "$(dirname "$0")" && pwd)  # check_lfload.py
skip() { echo "SKIP: $*"; exit 77; }
fail() { echo "FAIL: $*"; exit 1; }
[[ $(id -u) -eq 0 ]] || skip "needs root (ip netns add, ip link, tc)"
for p in ip tc ss python3 bc; do command -v "$p" >/dev/null || skip "$p not found"; done

T=$(mktemp -d /tmp/lf-linkfault.XXXXXX)
NS_S=lfls$$ NS_C=lflc$$ VS=lfvs$$ VC=lfvc$$
net=10.$((200 + $$ % 50)).$(($$ / 50 % 250))
ADDR_S=$net.1 ADDR_C=$net.2 PORT=7878
pids=()
cleanup() {
  [[ $BASHPID == "$$" ]] || return 0  # not in a command substitution's subshell
  for pid in "${pids[@]}"; do kill -9 "$pid" 2>/dev/null; done
  wait 2>/dev/null
  ip netns del "$NS_S" 2>/dev/null
  ip netns del "$NS_C" 2>/dev/null
  rm -rf "$T"
}
trap cleanup EXIT
trap 'exit 1' INT TERM

ip netns add "$NS_S" 2>"$T/netns.err" || skip "no network namespaces here: $(cat "$T/netns.err")"
ip netns add "$NS_C" 2>"$T/netns.err" || skip "no network namespaces here: $(cat "$T/netns.err")"
ip -n "$NS_S" link add "$VS" type veth peer name "$VC" netns "$NS_C" 2>"$T/veth.err" \
  || skip "no veth pair here: $(cat "$T/veth.err")"
ip -n "$NS_S" addr add "$ADDR_S/24" dev "$VS" && ip -n "$NS_C" addr add "$ADDR_C/24" dev "$VC" \
  || fail "could not address the veth pair"
for ns in "$NS_S" "$NS_C"; do ip -n "$ns" link set lo up || fail "lo up in $ns"; done
link() {  # up|down: both ends
  ip -n "$NS_S" link set "$VS" "$1" && ip -n "$NS_C" link set "$VC" "$1"
}
shape() {  # RATE: tbf on both ends (add or replace)
  ip netns exec "$NS_S" tc qdisc replace dev "$VS" root tbf rate "$1" burst 32kbit latency 50ms \
    && ip netns exec "$NS_C" tc qdisc replace dev "$VC" root tbf rate "$1" burst 32kbit latency 50ms
}
link up || fail "could not bring the veth pair up"
# Base rate: the 3 streams (about 0.8 MB) take about 2 s, so a fault lands mid-stream.
BASE=4mbit
shape $BASE 2>"$T/tc.err" || skip "tc tbf is not available here: $(cat "$T/tc.err")"

mkdir -p "$T/models"
"$lfbuild" spp --scene cube --level 2 --resolution 32 -o "$T/models/cube.lfm" --quiet >"$T/lfbuild.out" 2>&1 \
  || { cat "$T/lfbuild.out"; fail "lfbuild could not build the test model"; }
chunks=$(sed -n 's/.*: \([0-9]*\) images,.*/\1/p' "$T/lfbuild.out")  # one chunk per image (leaf pencil)
[[ $chunks -gt 0 ]] || { cat "$T/lfbuild.out"; fail "no image count in lfbuild's output"; }
CLIENTS=3

start_server() {
  ip netns exec "$NS_S" "$lfserve" --listen "$ADDR_S:$PORT" --models "$T/models" --socket-send-buffer-bytes 16384 \
    --log-level warn >>"$T/lfserve.out" 2>>"$T/lfserve.err" &
  spid=$!
  pids+=($spid)
  for _ in $(seq 100); do
    [[ -n $(ip netns exec "$NS_S" ss -tlnH "sport = :$PORT") ]] && return 0
    sleep 0.05
  done
  cat "$T/lfserve.err"
  fail "lfserve did not listen on $ADDR_S:$PORT"
}
start_server

# Established client connections seen from the server's side.
conns() { ip netns exec "$NS_S" ss -tnH state established "sport = :$PORT" | wc -l; }
# Wait until every client is streaming, then a little more: "mid-stream".
wait_streaming() {
  for _ in $(seq 200); do [[ $(conns) -ge $CLIENTS ]] && break; sleep 0.02; done
  sleep 0.3
}

load() {  # NAME EXTRA_FLAGS...: lfload in the client namespace, in the background
  local name=$1; shift
  ip netns exec "$NS_C" "$lfload" --connect "$ADDR_S:$PORT" --allow-remote --model cube --clients $CLIENTS \
    --duration 40 --threads 2 --receive-buffer-bytes 16384 --decode --verify-dir "$T/models" --json \
    --connect-timeout-ms 1000 --io-timeout-ms 1000 "$@" >"$T/$name.json" 2>"$T/$name.err" &
  lp=$!
  pids+=($lp)
}

# One fault under lfload: FAULT runs mid-stream, then every stream must complete.
run_fault() {  # NAME FAULT
  local name=$1 fault=$2
  local t0=$(date +%s.%N)
  load "$name" --reconnect-attempts 10 --reconnect-backoff-ms 100
  wait_streaming
  kill -0 "$lp" 2>/dev/null || fail "$name: lfload finished before the fault (no fault mid-stream)"
  $fault
  wait $lp
  local rc=$?
  local wall=$(echo "$(date +%s.%N) - $t0" | bc)
  "$here/check_lfload.py" "$T/$name.json" "$name" "$CLIENTS" "$chunks" "$rc" "$wall" "${LF_LINK_FAULT_TIMES:-}" \
    || { cat "$T/$name.err"; fail "$name: see above"; }
}

# 0. No fault: the time the others compare with.
nofault() { :; }
run_fault no_fault nofault

# 1. Link down for 3 s, then up (with LFVIEW, a headless lfview streams through it too).
# lfview starts once lfload's streams share the link (alone on it, its stream
# could finish before the fault), and the link goes down at its first frame.
start_view() {
  tv0=$(date +%s.%N)
  ip netns exec "$NS_C" "$lfview" --headless --renderer cpu --threads 1 --width 64 --height 48 \
    --connect "$ADDR_S:$PORT" --model cube --frames 2 --until-complete --realtime --target-fps 20 \
    --timeout-ms 40000 --json-log "$T/lfview.jsonl" >"$T/lfview.out" 2>"$T/lfview.err" &
  vp=$!
  pids+=($vp)
  for _ in $(seq 250); do [[ -s $T/lfview.jsonl ]] && break; sleep 0.02; done
}
flap() {
  if [[ -n $lfview ]]; then
    start_view
    [[ -s $T/lfview.jsonl ]] || fail "lfview logged no frame before the link went down"
    tail -n 1 "$T/lfview.jsonl" | grep -q '"complete":false' || fail "lfview's stream was complete before the fault"
  fi
  link down || fail "link down"
  echo "link down at $(conns) established connection(s) on the server's side"
  sleep 3
  link up || fail "link up"
}
run_fault link_down_3s flap
if [[ -n $lfview ]]; then
  wait $vp
  vrc=$?
  tv=$(echo "$(date +%s.%N) - $tv0" | bc)
  [[ $vrc == 0 ]] || { tail -5 "$T/lfview.err"; fail "lfview exited $vrc after the 3 s link-down"; }
  tail -n 1 "$T/lfview.jsonl" | grep -q '"complete":true' || { tail -n 1 "$T/lfview.jsonl"; fail "lfview's stream did not complete"; }
  line=$(printf 'link_down_3s lfview: exit 0, stream complete after %.2f s, %s frames' "$tv" "$(wc -l < "$T/lfview.jsonl")")
  echo "$line"
  [[ -n ${LF_LINK_FAULT_TIMES:-} ]] && echo "$line" >> "$LF_LINK_FAULT_TIMES"
fi
python3 -c "import json,sys; sys.exit(0 if json.load(open('$T/link_down_3s.json'))['reconnects'] > 0 else 1)" \
  || fail "link_down_3s: no stream reconnected (the 1 s I/O timeout should have fired during 3 s of silence)"

# 2. Shaped to 1 Mbit/s mid-stream.
slow() { shape 1mbit || fail "tc change to 1mbit"; echo "shaped to 1 Mbit/s at $(conns) established connection(s)"; }
run_fault shape_1mbit slow
shape $BASE || fail "tc back to $BASE"

# 3. kill -9 of lfserve, restarted on the same address.
restart() {
  kill -9 "$spid" || fail "kill -9 lfserve"
  wait "$spid" 2>/dev/null
  echo "lfserve killed (kill -9); restarting on $ADDR_S:$PORT"
  start_server
}
run_fault kill9_restart restart
python3 -c "import json,sys; sys.exit(0 if json.load(open('$T/kill9_restart.json'))['reconnects'] > 0 else 1)" \
  || fail "kill9_restart: no stream reconnected after lfserve was killed"

# 4. Cut for good: lfload gives up after its limit, names the cause, exits non-zero.
t0=$(date +%s.%N)
load link_cut --reconnect-attempts 3 --reconnect-backoff-ms 100
wait_streaming
kill -0 "$lp" 2>/dev/null || fail "link_cut: lfload finished before the cut"
link down || fail "link down"
echo "link cut for good at $(conns) established connection(s)"
wait $lp
rc=$?
wall=$(echo "$(date +%s.%N) - $t0" | bc)
[[ $rc != 0 ]] || { cat "$T/link_cut.json"; fail "link_cut: lfload exited 0 with the link cut"; }
python3 - "$T/link_cut.json" "$CLIENTS" "$rc" "$wall" "${LF_LINK_FAULT_TIMES:-}" <<'PY' || { cat "$T/link_cut.err"; fail "link_cut: see above"; }
import json, sys
path, clients, rc, wall, times = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4]), sys.argv[5]
j = json.load(open(path))
line = (f"link_cut: lfload exit {rc}, {j['completed']}/{clients} completed, {j['errors']} errors, "
        f"{j['unfinished']} unfinished, {j['reconnects']} reconnects, wall {wall:.2f} s")
print(line)
if times: open(times, "a").write(line + "\n")
for k, v in j["error_kinds"].items(): print(f"  error x{v}: {k}")
bad = []
if j["completed"] == clients: bad.append("every stream completed over a cut link")
if j["errors"] + j["unfinished"] != clients - j["completed"]: bad.append("failed streams not all counted")
if j["unfinished"]: bad.append(f"{j['unfinished']} streams ran into --duration instead of giving up")
kinds = " ".join(j["error_kinds"].keys()).lower()
if not any(w in kinds for w in ("reconnect", "gave up", "giving up")): bad.append("no error names the reconnect limit")
if not any(w in kinds for w in ("timeout", "timed out", "unreachable", "refused", "reset", "silence")):
    bad.append("no error names the cause")
if bad: print("FAIL:", "; ".join(bad)); sys.exit(1)
PY
echo "ok: $CLIENTS streams over a veth pair survived a 3 s link-down, 1 Mbit/s shaping and a kill -9 restart of lfserve; a cut link made lfload give up with exit $rc"
