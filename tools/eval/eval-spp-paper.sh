#!/usr/bin/env bash
# SPP at the paper's scale: 256-texel pencil images, uniform levels 3..5, 512x512
# views over the 8 standard viewpoints, on built-in and real (textured) meshes.
# One model per row (scene x level x texel samples K x coding), each built with
# lfbuild, rendered with every kernel with and without depth correction
# (lftool render --standard-views), compared with the ground truth; then a CSV,
# a markdown table and the PSNR-against-bytes plot (docs/spp-eval.md).
#
#   deploy/build.sh && cmake --build build -j2 --target lfbuild lftool
#   SCENES=/usr/share/assimp/models/Collada/duck.dae LEVELS=3 PARTS=lossless tools/eval/eval-spp-paper.sh
#   PARTS="aa rate" tools/eval/eval-spp-paper.sh      # more rows; rows already measured are kept
#   PARTS=report tools/eval/eval-spp-paper.sh         # CSV, table and plot from the rows measured so far
#
# Rows are staged: each finished row leaves $WORK/rows/NAME.{build,eval,wall}.json
# and is skipped by later runs (RERUN=1 measures it again), so a shared machine
# can run a part at a time. PARTS (default "lossless report"):
#   lossless  K = 1, lossless, every scene x level
#   aa        K in $KS (default "2 3"), lossless, every scene x level in $AA_LEVELS
#   rate      --target-psnr T for T in $TARGETS (default "34 38 42"), K in $RATE_KS (default 1),
#             every scene x level in $RATE_LEVELS; $RATE_ARGS are added to those builds
#   report    $OUT/spp-eval.csv, $OUT/spp-eval-table.md, $OUT/spp-eval-psnr_vs_bytes.png
# Environment: BUILD_DIR (build), WORK (/tmp/lf-eval-spp), OUT (docs/img), RES (256),
# VIEW (512), SS (ground truth supersampling, 2), LEVELS ("3"), SCENES (below),
# CONFIGS (the six kernel configurations), THREADS (0 = all cores), KEEP=1 keeps
# the model files. Wall time of every row goes to its .wall.json and the table.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
BUILD_DIR=${BUILD_DIR:-$ROOT/build}
case $BUILD_DIR in /*) ;; *) BUILD_DIR=$ROOT/$BUILD_DIR ;; esac
WORK=${WORK:-/tmp/lf-eval-spp}
OUT=${OUT:-$ROOT/docs/img}
RES=${RES:-256}
VIEW=${VIEW:-512}
SS=${SS:-2}
LEVELS=${LEVELS:-3}
AA_LEVELS=${AA_LEVELS:-$LEVELS}
RATE_LEVELS=${RATE_LEVELS:-$LEVELS}
KS=${KS:-2 3}
RATE_KS=${RATE_KS:-1}
TARGETS=${TARGETS:-34 38 42}
RATE_ARGS=${RATE_ARGS:-}
THREADS=${THREADS:-0}
ZSTD=${ZSTD:-9}
PARTS=${PARTS:-lossless report}
RERUN=${RERUN:-0}
KEEP=${KEEP:-0}
M=/usr/share/assimp/models
SCENES=${SCENES:-"$M/Collada/duck.dae $M/glTF/CesiumMilkTruck/CesiumMilkTruck.gltf $M/PLY/Wuson.ply spheres"}
CONFIGS=${CONFIGS:-constant,constant+dc@64/0.5,linear-small,linear-small+dc@64/0.5,linear-large,linear-large+dc@64/0.5}
PY=/usr/bin/python3

LFBUILD=$BUILD_DIR/server/lfbuild
LFTOOL=$BUILD_DIR/server/lftool
for b in "$LFBUILD" "$LFTOOL"; do
  [ -x "$b" ] || { echo "eval-spp-paper: $b is missing: build lfbuild and lftool first (or set BUILD_DIR)" >&2; exit 2; }
done
for s in $SCENES; do
  case $s in */*) [ -f "$s" ] || { echo "eval-spp-paper: scene $s is missing (apt-get install assimp-testmodels)" >&2; exit 2; } ;; esac
done
mkdir -p "$WORK/rows" "$WORK/truth"

has() { case " $PARTS " in *" $1 "*) return 0 ;; esac; return 1; }
tag() { basename "$1" | sed 's/\.[^.]*$//; s/[^A-Za-z0-9]/_/g'; }

# row SCENE LEVEL K CODING: CODING is "lossless" or "tNN" (--target-psnr NN).
row() {
  local scene=$1 level=$2 k=$3 coding=$4
  local name
  name="$(tag "$scene")-L$level-k$k-$coding"
  local base=$WORK/rows/$name
  if [ "$RERUN" != 1 ] && [ -s "$base.eval.json" ] && [ -s "$base.wall.json" ]; then
    echo "eval-spp-paper: $name: measured already" >&2
    return 0
  fi
  local extra=()
  [ "$k" != 1 ] && extra+=(--texel-samples "$k")
  if [ "$coding" != lossless ]; then
    extra+=(--target-psnr "${coding#t}")
    # shellcheck disable=SC2206
    [ -n "$RATE_ARGS" ] && extra+=($RATE_ARGS)
  fi
  echo "eval-spp-paper: $name: building ($(date -u +%H:%M:%S), load $(cut -d' ' -f1 /proc/loadavg))" >&2
  local t0 t1 t2
  t0=$(date +%s.%N)
  "$LFBUILD" spp --scene "$scene" --level "$level" --resolution "$RES" --plane depth --zstd-level "$ZSTD" \
      --threads "$THREADS" --quiet --json "${extra[@]}" -o "$WORK/$name.lfm" > "$base.build.json.tmp"
  t1=$(date +%s.%N)
  "$LFTOOL" render --model "$WORK/$name.lfm" --scene "$scene" --standard-views --width "$VIEW" --height "$VIEW" \
      --supersample "$SS" --level "$level" --configs "$CONFIGS" --threads "$THREADS" --truth-dir "$WORK/truth" \
      --json > "$base.eval.json.tmp"
  t2=$(date +%s.%N)
  local build_s render_s
  build_s=$(awk "BEGIN { printf \"%.2f\", $t1 - $t0 }")
  render_s=$(awk "BEGIN { printf \"%.2f\", $t2 - $t1 }")
  mv "$base.build.json.tmp" "$base.build.json"
  mv "$base.eval.json.tmp" "$base.eval.json"
  printf '{"scene":"%s","level":%s,"texel_samples":%s,"coding":"%s","build_wall_s":%s,"render_wall_s":%s,"load_avg":"%s","date":"%s"}\n' \
      "$scene" "$level" "$k" "$coding" "$build_s" "$render_s" \
      "$(cut -d' ' -f1-3 /proc/loadavg)" "$(date -u +%Y-%m-%dT%H:%M:%SZ)" > "$base.wall.json"
  [ "$KEEP" = 1 ] || rm -f "$WORK/$name.lfm"
  echo "eval-spp-paper: $name: build $build_s s, renders $render_s s" >&2
}

T0=$(date +%s)
for scene in $SCENES; do
  if has lossless; then for l in $LEVELS; do row "$scene" "$l" 1 lossless; done; fi
  if has aa; then for l in $AA_LEVELS; do for k in $KS; do row "$scene" "$l" "$k" lossless; done; done; fi
  if has rate; then
    for l in $RATE_LEVELS; do for k in $RATE_KS; do for t in $TARGETS; do row "$scene" "$l" "$k" "t$t"; done; done; done
  fi
done
echo "eval-spp-paper: parts '$PARTS' measured in $(( $(date +%s) - T0 )) s" >&2

if has report; then
  mkdir -p "$OUT"
  "$PY" "$ROOT/tools/eval/plots/spp_eval_plots.py" --rows "$WORK/rows" --out "$OUT" --prefix spp-eval \
      --title "SPP, $RES-texel pencils, ${VIEW}x$VIEW views"
fi
