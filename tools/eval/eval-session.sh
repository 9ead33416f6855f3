#!/usr/bin/env bash
# Quality over time of streamed sessions (docs/session-quality.md): builds a 2SP
# and an SPP model of SCENE, runs `lftool eval-session --policy all` for each
# over each bandwidth trace (a real shaped link as root: network namespaces +
# tc tbf; else a paced relay), and writes the plots and one table.
#
#   BUILD=build ./tools/eval/eval-session.sh            # OUT=eval-session-out
#   DOCS=1 ./tools/eval/eval-session.sh                 # also copy plots + table to docs/img/
#
# Everything is overridable: SCENE, CAMERA (lfview camera trace), TRACES
# (names in tools/eval/bandwidth/), DURATION_MS, WIDTH, HEIGHT, FPS, KINDS,
# SPP_ARGS / TSP_ARGS (lfbuild flags), KERNEL_SPP / KERNEL_2SP, VIEWER_ARGS
# (lfview flags), LFTOOL / LFBUILD / LFSERVE (binaries), EXTRA (more
# eval-session flags).
set -euo pipefail
cd "$(dirname "$0")/../.."
BUILD=${BUILD:-build}
OUT=${OUT:-eval-session-out}
SCENE=${SCENE:-/usr/share/assimp/models/PLY/Wuson.ply}
CAMERA=${CAMERA:-tools/eval/traces/orbit-swings.jsonl}
TRACES=${TRACES:-"const-5 const-25 const-100"}
KINDS=${KINDS:-"2sp spp"}
DURATION_MS=${DURATION_MS:-7800}
WIDTH=${WIDTH:-320}
HEIGHT=${HEIGHT:-320}
FPS=${FPS:-15}
SPP_ARGS=${SPP_ARGS:-"--level 2 --resolution 256 --plane fit --target-psnr 38"}
# 2SP at level 4 (5.9 MB: its transfer takes ~1.9 s at 25 Mbit/s, so the order
# of the chunks matters; the build takes 1.3 min of CPU, ~3 min on a loaded
# 2-core machine).
TSP_ARGS=${TSP_ARGS:-"--max-level 4 --threshold 3e-3 --rays-per-pair 2 --codebook 4096 --seed 1"}
EXTRA=${EXTRA:-}
# The viewer's CPU renderer by default: on these GPU-less machines Mesa's
# llvmpipe takes seconds to compile the first frame's shaders under load,
# which would be measured as streaming time.
# --depth 9: the deepest level received, always (the frame-rate controller on a
# loaded 2-core machine would pick coarse depths and hide what streaming does).
VIEWER_ARGS=${VIEWER_ARGS:---renderer cpu --depth 9}
KERNEL_SPP=${KERNEL_SPP:-linear-large}
KERNEL_2SP=${KERNEL_2SP:-linear}
LFTOOL=${LFTOOL:-$BUILD/server/lftool}
LFBUILD=${LFBUILD:-$BUILD/server/lfbuild}
LFSERVE=${LFSERVE:-$BUILD/server/lfserve/lfserve}
for b in "$LFTOOL" "$LFBUILD" "$LFSERVE" "$BUILD/client/lfview/lfview"; do
  [ -x "$b" ] || { echo "eval-session.sh: $b is missing (build first: ./deploy/build.sh)" >&2; exit 1; }
done
[ -f "$CAMERA" ] || { echo "eval-session.sh: camera trace $CAMERA not found" >&2; exit 1; }
mkdir -p "$OUT/models"
stem=$(basename "${SCENE%.*}")

declare -A MODEL
for kind in $KINDS; do
  m="$OUT/models/${stem}-${kind}.lfm"
  args=$SPP_ARGS
  [ "$kind" = 2sp ] && args=$TSP_ARGS
  # Rebuilt when the build flags differ from those it was built with.
  if [ ! -f "$m" ] || [ "$(cat "$m.args" 2>/dev/null)" != "$args" ]; then
    echo "== building $m" >&2
    if [ "$kind" = spp ]; then
      # shellcheck disable=SC2086
      "$LFBUILD" spp --scene "$SCENE" $SPP_ARGS -o "$m" --quiet --json > "$m.json"
    else
      # shellcheck disable=SC2086
      "$LFBUILD" 2sp --scene "$SCENE" $TSP_ARGS -o "$m" --quiet --json > "$m.json"
    fi
    echo "$args" > "$m.args"
  fi
  MODEL[$kind]=$m
done

specs=()
for kind in $KINDS; do
  for tr in $TRACES; do
    dir="$OUT/${kind}-${tr}"
    echo "== $kind over $tr -> $dir" >&2
    kernel=$KERNEL_SPP
    [ "$kind" = 2sp ] && kernel=$KERNEL_2SP
    # shellcheck disable=SC2086
    "$LFTOOL" eval-session --kernel "$kernel" --model "${MODEL[$kind]}" --scene "$SCENE" --camera-trace "$CAMERA" \
      --bandwidth-trace "tools/eval/bandwidth/$tr.txt" --out "$dir" --policy all --duration-ms "$DURATION_MS" \
      --width "$WIDTH" --height "$HEIGHT" --target-fps "$FPS" --lfserve "$LFSERVE" \
      --plot-script "$PWD/tools/eval/plots/session_plot.py" --viewer-args "$VIEWER_ARGS" $EXTRA --json > "$dir.json"
    specs+=("${kind} ${tr}=$dir/session.json")
  done
done
python3 tools/eval/plots/session_table.py "${specs[@]}" | tee "$OUT/table.md"
if [ "${DOCS:-0}" = 1 ]; then
  mkdir -p docs/img
  for kind in $KINDS; do
    for tr in $TRACES; do cp "$OUT/${kind}-${tr}/session.png" "docs/img/session-${stem}-${kind}-${tr}.png"; done
  done
  cp "$OUT/table.md" "docs/img/session-${stem}-table.md"
fi
