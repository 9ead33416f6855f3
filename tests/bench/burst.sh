#!/bin/bash
# The burst: N clients at once against a fresh lfserve, lfserve and lfload on
# this machine's cores; RUNS runs, one summary line each (p50 / p99 ms of the
# way to level 0, the server's phases, CPU seconds, errors, the load average).
#
#   tests/bench/burst.sh [RUNS] [-- extra lfload flags]
#   env: BUILD (build), LFSERVE / LFLOAD (binaries; default from BUILD),
#        MODELS (/tmp/lf-burst-models: small.lfm is built there when missing),
#        CLIENTS (1000), RAMP (0), DURATION (10), OUT (a directory for the JSON
#        reports; default a new one under /tmp), SERVE_ARGS (extra lfserve flags)
#
# Side by side: LFSERVE=old/lfserve tests/bench/burst.sh 3; tests/bench/burst.sh 3
set -euo pipefail
cd "$(dirname "$0")/../.."
RUNS=5
if [[ $# -gt 0 && $1 != -- ]]; then RUNS=$1; shift; fi
[[ ${1:-} == -- ]] && shift
BUILD=${BUILD:-build}
LFSERVE=${LFSERVE:-$BUILD/server/lfserve/lfserve}
LFLOAD=${LFLOAD:-$BUILD/client/lfload/lfload}
MODELS=${MODELS:-/tmp/lf-burst-models}
CLIENTS=${CLIENTS:-1000}
RAMP=${RAMP:-0}
DURATION=${DURATION:-10}
OUT=${OUT:-$(mktemp -d /tmp/lf-burst.XXXXXX)}
mkdir -p "$MODELS" "$OUT"
if [[ ! -f $MODELS/small.lfm ]]; then
  # About 154 KB: a 49,931-byte header (49,219 of it the VQ codebook), level 0
  # one 5,557-byte chunk, levels 1 and 2 61,117 and 37,462 bytes.
  "$BUILD/server/lfbuild" 2sp --scene spheres --max-level 2 --codebook 1024 -o "$MODELS/small.lfm" >/dev/null
fi
ulimit -n 65536 2>/dev/null || ulimit -n "$(ulimit -Hn)"
for i in $(seq 1 "$RUNS"); do
  log=$(mktemp)
  "$LFSERVE" --listen 127.0.0.1:0 --models "$MODELS" --metrics-listen 127.0.0.1:0 --log-level warn \
    --max-clients 12000 --max-connections-per-address 12000 ${SERVE_ARGS:-} >"$log" 2>&1 &
  pid=$!
  for _ in $(seq 100); do grep -q "^listening on" "$log" && break; sleep 0.05; done
  port=$(sed -n 's/^listening on 127.0.0.1:\([0-9]*\)$/\1/p' "$log")
  mport=$(sed -n 's/^metrics on 127.0.0.1:\([0-9]*\)$/\1/p' "$log")
  load=$(cut -d' ' -f1 /proc/loadavg)
  json=$OUT/run$i.json
  "$LFLOAD" --connect "127.0.0.1:$port" --model small --clients "$CLIENTS" --ramp-up "$RAMP" --hold \
    --duration "$DURATION" --metrics-url "http://127.0.0.1:$mport/metrics" --server-pid "$pid" --json "$@" >"$json" || true
  kill "$pid"; wait "$pid" 2>/dev/null || true
  rm -f "$log"
  python3 - "$json" "$load" <<'EOF'
import json, sys
j = json.load(open(sys.argv[1]))
def p(k):
    v = j.get(k) or {}
    return "%.0f/%.0f" % (v.get('p50', -1), v.get('p99', -1))
srv = j.get('server', {})
print("load %s  errors %d unfinished %d completed %d  ttfl %s  launch_lag %s connect %s hello_sent %s welcome %s "
      "stream_start %s first_chunk %s  cpu s serve/load %s/%s" % (
      sys.argv[2], j['errors'], j['unfinished'], j['completed'], p('ttfl_ms'), p('launch_lag_ms'), p('connect_ms'),
      p('hello_sent_ms'), p('welcome_ms'), p('stream_start_ms'), p('first_chunk_ms'), srv.get('cpu_seconds'),
      j['client']['cpu_seconds']))
ph = srv.get('phases_ms', {})
print("    server p50_le/p99_le(mean):", " ".join("%s %g/%g(%.0f)" % (k.replace('_ms', ''), v['p50_le'], v['p99_le'], v['mean'])
                                         for k, v in ph.items()))
EOF
done
echo "reports in $OUT"
