#!/usr/bin/env bash
# The README's first command: installs what is missing, builds, and runs the
# product's main job end to end:
#   1. builds two demo models of the built-in "spheres" scene (2SP and SPP),
#   2. starts lfserve on a free loopback port serving them,
#   3. streams each to lfview: a window when a display exists (close it to go
#      on), otherwise headless frames in demo-out/ plus a per-level summary.
# Environment: BUILD_DIR (default build), OUT (default demo-out), SCENE
# (default spheres; any built-in name or mesh path).
set -euo pipefail
cd "$(dirname "$0")/.."
./deploy/install-deps.sh
./deploy/build.sh
B=${BUILD_DIR:-build}
OUT=${OUT:-demo-out}
SCENE=${SCENE:-spheres}
LFTOOL=$B/server/lftool
LFBUILD=$B/server/lfbuild
LFSERVE=$B/server/lfserve/lfserve
LFVIEW=$B/client/lfview/lfview
mkdir -p "$OUT/models"

echo "== geometry: the 2SP and SPP sphere subdivisions"
"$LFTOOL" sphere stats --generator 2sp --level 5 --json
"$LFTOOL" sphere stats --generator spp --level 5 --json
"$LFTOOL" sphere raster --generator 2sp --level 3 --width 300 --height 300 \
  --eye 0,0.4,2.6 --fov 50 --out "$OUT/patch-map-2sp-l3.png"

echo "== building demo models of '$SCENE' (2SP level 3, SPP level 3)"
"$LFBUILD" 2sp --scene "$SCENE" --max-level 3 --rays-per-pair 2 -o "$OUT/models/demo-2sp.lfm" --json \
  > "$OUT/demo-2sp.build.json"
"$LFBUILD" spp --scene "$SCENE" --level 3 --resolution 96 --plane depth -o "$OUT/models/demo-spp.lfm" --json \
  > "$OUT/demo-spp.build.json"
for k in 2sp spp; do
  python3 -c 'import json,sys; j=json.load(open(sys.argv[1])); print("  %s: %s bytes in the file, built in %.1f s" % (sys.argv[2], j["bytes"]["file"], j["build_seconds"]))' \
    "$OUT/demo-$k.build.json" "$k"
done
"$LFTOOL" truth "$SCENE" --eye 2.2,1.4,2.0 --look 0,0,0 --fov 40 --width 480 --height 360 --out "$OUT/truth.png" >/dev/null

echo "== starting lfserve"
"$LFSERVE" --listen 127.0.0.1:0 --models "$OUT/models" --log-level warn > "$OUT/lfserve.out" 2> "$OUT/lfserve.log" &
SERVER=$!
trap 'kill -TERM $SERVER 2>/dev/null || true; wait $SERVER 2>/dev/null || true' EXIT
ADDR=""
for _ in $(seq 1 100); do
  ADDR=$(sed -n 's/^listening on //p' "$OUT/lfserve.out" | head -n1)
  [ -n "$ADDR" ] && break
  kill -0 $SERVER 2>/dev/null || { cat "$OUT/lfserve.log" >&2; echo "demo: lfserve exited" >&2; exit 1; }
  sleep 0.1
done
[ -n "$ADDR" ] || { echo "demo: lfserve did not print its address" >&2; exit 1; }
echo "  lfserve listening on $ADDR"

for MODEL in demo-2sp demo-spp; do
  echo "== streaming $MODEL to lfview"
  if [ -n "${DISPLAY:-}" ]; then
    # A window: streams and sharpens on screen (~2 MB/s simulated); Esc or Q closes it.
    "$LFVIEW" --connect "$ADDR" --model "$MODEL" --simulate-bandwidth 2000000 --target-fps 30
  else
    mkdir -p "$OUT/lfview-$MODEL"
    "$LFVIEW" --headless --connect "$ADDR" --model "$MODEL" --frames 90 --until-complete \
      --camera-path orbit --simulate-bandwidth 2000000 --save-on-level --save-every 30 \
      --out "$OUT/lfview-$MODEL" --json-log "$OUT/lfview-$MODEL/frames.jsonl"
    python3 - "$OUT/lfview-$MODEL/frames.jsonl" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
seen = set()
for r in rows:
    if r["levels_complete"] not in seen:
        seen.add(r["levels_complete"])
        print("  t=%7.0f ms  levels %d  %9d bytes  depth %.2f  %6.1f ms/frame  %s"
              % (r["t_ms"], r["levels_complete"], r["bytes_received"], r["depth"], r["frame_ms"], r.get("renderer", "")))
PY
  fi
done
echo "demo: done; pictures and logs in $OUT/"
