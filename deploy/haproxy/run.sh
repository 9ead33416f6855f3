#!/usr/bin/env bash
# Renders haproxy.cfg.in for a fleet of lfserve and runs HAProxy in the
# foreground (docs/fleet.md).
#
#   deploy/haproxy/run.sh --listen 127.0.0.1:7878 \
#       --server 127.0.0.1:7001,127.0.0.1:9001 --server 127.0.0.1:7002,127.0.0.1:9002 ...
#
# --server ADDR,METRICS: an lfserve's --listen and --metrics-listen addresses
#   (HOST:PORT each; the health check is GET /ready on METRICS).
# --listen HOST:PORT     where clients connect (default 127.0.0.1:7878)
# --stats-socket PATH    HAProxy's admin socket (default DIR/haproxy.sock)
# --dir DIR              where haproxy.cfg is written (default a new temporary directory)
# --check-inter MS       health-check interval (default 200ms)
# --maxconn N            connection limit (default 4096)
# --socket-buffer BYTES  tune.sndbuf.client and tune.rcvbuf.server (default 262144)
# --config-only          write DIR/haproxy.cfg, print its path and exit
# HAPROXY=path           the haproxy binary (default: haproxy on PATH)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
listen=127.0.0.1:7878 dir="" sock="" inter=200ms maxconn=4096 sockbuf=262144 config_only=0
servers=()
die() { echo "run.sh: $*" >&2; exit 2; }
hostport() { [[ $1 =~ ^(\[[0-9a-fA-F:.]+\]|[A-Za-z0-9_.-]+):[0-9]{1,5}$ ]] || die "$2: '$1' is not HOST:PORT"; }
while [[ $# -gt 0 ]]; do
  case $1 in
    --listen) listen=${2:?--listen needs HOST:PORT}; shift 2 ;;
    --server) servers+=("${2:?--server needs ADDR,METRICS}"); shift 2 ;;
    --stats-socket) sock=${2:?}; shift 2 ;;
    --dir) dir=${2:?}; shift 2 ;;
    --check-inter) inter=${2:?}; shift 2 ;;
    --maxconn) maxconn=${2:?}; shift 2 ;;
    --socket-buffer) sockbuf=${2:?}; shift 2 ;;
    --config-only) config_only=1; shift ;;
    -h|--help) sed -n '2,19p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done
[[ ${#servers[@]} -gt 0 ]] || die "no --server given"
hostport "$listen" --listen
[[ $maxconn =~ ^[0-9]+$ && $maxconn -gt 0 ]] || die "--maxconn must be a positive number, got '$maxconn'"
[[ $sockbuf =~ ^[0-9]+$ && $sockbuf -ge 4096 ]] || die "--socket-buffer must be a number of bytes >= 4096, got '$sockbuf'"
[[ $inter =~ ^[0-9]+(ms|s)?$ ]] || die "--check-inter must be like 200ms, got '$inter'"
[[ -n $dir ]] || dir=$(mktemp -d /tmp/lf-haproxy.XXXXXX)
mkdir -p "$dir"
[[ -n $sock ]] || sock=$dir/haproxy.sock
lines="" n=0
for s in "${servers[@]}"; do
  addr=${s%%,*} metrics=${s#*,}
  [[ $s == *,* ]] || die "--server '$s' must be ADDR,METRICS"
  hostport "$addr" "--server address"
  hostport "$metrics" "--server metrics address"
  n=$((n + 1))
  mhost=${metrics%:*} mport=${metrics##*:}
  lines+="    server lfserve$n $addr check addr $mhost port $mport"$'\n'
done
cfg=$dir/haproxy.cfg
sed -e "s|@LISTEN@|$listen|" -e "s|@STATS_SOCKET@|$sock|" -e "s|@MAXCONN@|$maxconn|" -e "s|@CHECK_INTER@|$inter|" -e "s|@SOCKBUF@|$sockbuf|" \
  -e "/@SERVERS@/d" "$here/haproxy.cfg.in" > "$cfg.tmp"
printf '%s' "$lines" >> "$cfg.tmp"
mv "$cfg.tmp" "$cfg"
haproxy=${HAPROXY:-haproxy}
command -v "$haproxy" >/dev/null || die "haproxy not found (Debian: apt-get install haproxy; deploy/install-deps.sh installs it)"
"$haproxy" -c -q -f "$cfg" || die "haproxy refused $cfg"
if [[ $config_only -eq 1 ]]; then echo "$cfg"; exit 0; fi
exec "$haproxy" -db -f "$cfg"
