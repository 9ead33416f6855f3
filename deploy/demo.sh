#!/usr/bin/env bash
# The README's first command: installs what is missing, builds, and runs the
# product's main job. What it runs grows with the product (see README).
set -euo pipefail
cd "$(dirname "$0")/.."
./deploy/install-deps.sh
./deploy/build.sh
B=${BUILD_DIR:-build}
OUT=${OUT:-demo-out}
mkdir -p "$OUT"
echo "== sphere subdivisions (the geometry core)"
"$B/server/lftool" sphere stats --generator 2sp --level 5 --json
"$B/server/lftool" sphere stats --generator spp --level 5 --json
"$B/server/lftool" sphere raster --generator 2sp --level 3 --width 300 --height 300 \
  --eye 0,0.4,2.6 --fov 50 --out "$OUT/patch-map-2sp-l3.png"
echo "demo: wrote $OUT/patch-map-2sp-l3.png"
