#!/usr/bin/env bash
# Regenerates every speed/accuracy and cost plot and table of the README:
#   docs/img/trade-spheres-*.png, docs/img/trade-wuson-*.png   (lftool eval)
#   docs/img/load-scale.png                                      (lfserve + lfload)
# and the tables behind them, docs/img/*-table.md.
#
#   deploy/build.sh && tools/eval/trade.sh
#
# Environment: BUILD_DIR (default build), OUT (default docs/img), WORK (scratch,
# default /tmp/lf-trade), QUICK=1 (the --tiny grids and 100,1000 clients: a
# smoke run of a minute), NICE=-10 (run lfserve and lfload each in its own
# session at that autogroup nice when the machine is shared; needs root: plain
# nice(1) does not rank across sessions when CONFIG_SCHED_AUTOGROUP is on), CLIENTS (default 100,1000,5000),
# THREADS (build/render threads, default 0 = all cores), REPEATS (load runs per
# client count, default 3: the median run is plotted, all are tabled),
# PARTS (default "eval load"; "plots" redraws the eval plots from the CSVs
# already in $WORK without measuring again).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
BUILD_DIR=${BUILD_DIR:-$ROOT/build}
case $BUILD_DIR in /*) ;; *) BUILD_DIR=$ROOT/$BUILD_DIR ;; esac
OUT=${OUT:-$ROOT/docs/img}
WORK=${WORK:-/tmp/lf-trade}
QUICK=${QUICK:-0}
NICE=${NICE:-0}
CLIENTS=${CLIENTS:-100,1000,5000}
THREADS=${THREADS:-0}
REPEATS=${REPEATS:-3}
PARTS=${PARTS:-eval load}
PY=/usr/bin/python3   # Debian's python3 with python3-matplotlib

LFTOOL=$BUILD_DIR/server/lftool
LFBUILD=$BUILD_DIR/server/lfbuild
LFSERVE=$BUILD_DIR/server/lfserve/lfserve
LFLOAD=$BUILD_DIR/client/lfload/lfload
for b in "$LFTOOL" "$LFBUILD" "$LFSERVE" "$LFLOAD"; do
  [ -x "$b" ] || { echo "trade.sh: $b is missing: run deploy/build.sh first (or set BUILD_DIR)" >&2; exit 1; }
done
$PY -c 'import matplotlib' 2>/dev/null || { echo "trade.sh: $PY has no matplotlib (apt-get install python3-matplotlib)" >&2; exit 1; }
WUSON=/usr/share/assimp/models/PLY/Wuson.ply
[ -f "$WUSON" ] || { echo "trade.sh: $WUSON is missing (apt-get install assimp-testmodels)" >&2; exit 1; }
mkdir -p "$OUT" "$WORK"

# The grids. Render grid shared by both scenes: every kernel of both kinds,
# SPP depth correction off and on (one tmax/tmin pair), 4 standard views at 128x128.
RENDER=(--kernels constant,linear,linear-small,linear-large --depth-correct off,on --tmin 4 --tmax 64
        --planes depth --views 4 --width 128 --height 128 --threads "$THREADS")
SPHERES=(--scene spheres --kinds 2sp,spp --levels 1,2,3 --thresholds 2e-4,2e-3 --codebooks 256,4096
         --rays-per-pair 2 --spp-resolution 64 "${RENDER[@]}")
WUSON_GRID=(--scene "$WUSON" --kinds 2sp,spp --levels 1,2,3 --thresholds 2e-4 --codebooks 1024
            --rays-per-pair 2 --spp-resolution 64 "${RENDER[@]}")
if [ "$QUICK" = 1 ]; then
  SPHERES=(--scene spheres --tiny --threads "$THREADS")
  WUSON_GRID=(--scene "$WUSON" --tiny --threads "$THREADS")
  CLIENTS=100,1000
  REPEATS=1
fi

has() { case " $PARTS " in *" $1 "*) return 0 ;; esac; return 1; }

run_eval() {  # NAME ARGS...
  local name=$1; shift
  local dir=$WORK/eval-$name
  if ! has plots; then
    rm -rf "$dir"
    echo "trade.sh: lftool eval $name -> $dir" >&2
    "$LFTOOL" eval --out "$dir" --no-plots "$@" >"$WORK/eval-$name.summary.json"
  fi
  $PY "$ROOT/tools/eval/plots/trade_plots.py" --csv "$dir/eval.csv" --out "$OUT" --prefix "trade-$name-" \
      --title "$name" >&2
  mv "$OUT/trade-$name-trade_table.md" "$OUT/trade-$name-table.md"
  cp "$dir/eval.csv" "$OUT/trade-$name.csv"
}

T0=$(date +%s)
if has eval || has plots; then
  run_eval spheres "${SPHERES[@]}"
  run_eval wuson "${WUSON_GRID[@]}"
fi
has load || { echo "trade.sh: done in $(( $(date +%s) - T0 )) s; plots and tables in $OUT" >&2; exit 0; }

# How the server holds as clients grow: a small 2SP model of the built-in scene.
echo "trade.sh: load scale ($CLIENTS clients)" >&2
"$LFBUILD" 2sp --scene spheres --max-level 2 --codebook 1024 --threads "$THREADS" --quiet \
    -o "$WORK/load-small.lfm" >/dev/null
$PY "$ROOT/tools/eval/plots/load_scale.py" --lfserve "$LFSERVE" --lfload "$LFLOAD" --model-file "$WORK/load-small.lfm" \
    --out "$WORK/load" --clients "$CLIENTS" --rate 1000 --hold 3 --repeats "$REPEATS" --nice "$NICE" >&2
# The same 1,000 clients all at once (no ramp-up): the worst case for connects.
$PY "$ROOT/tools/eval/plots/load_scale.py" --lfserve "$LFSERVE" --lfload "$LFLOAD" --model-file "$WORK/load-small.lfm" \
    --out "$WORK/load" --clients 1000 --rate 1e9 --hold 3 --repeats "$REPEATS" --nice "$NICE" --prefix burst- >&2
cp "$WORK/load/load_scale.png" "$OUT/load-scale.png"
cp "$WORK/load/load_table.md" "$OUT/load-table.md"
cp "$WORK/load/burst-load_table.md" "$OUT/load-burst-table.md"
echo "trade.sh: done in $(( $(date +%s) - T0 )) s; plots and tables in $OUT" >&2
