#!/usr/bin/env bash
# 2SP accuracy/size/speed evaluation: for each scene x level x threshold, build
# a model (lfbuild 2sp --json), render it from the 8 standard viewpoints
# (ground_truth.h: distance 3, fov 40, cube-corner directions rotated 20 deg
# about y and 10 deg about x) with the constant and linear kernels, and compare
# with the ray-traced ground truth (lftool compare). Also: codebook sizes at one
# configuration, and PSNR per progressive prefix (--levels K) for the deepest
# model of each scene. Prints markdown tables; raw JSON lines go to OUT/*.jsonl.
#
#   tools/eval/eval-2sp.sh                       # defaults below (a few minutes, 2 cores)
#   SCENES="spheres" LEVELS="2 3 4 5" THRESHOLDS="1e-4 1e-3 1e-2" tools/eval/eval-2sp.sh
#
# Environment: BUILD (build dir with server/lfbuild and server/lftool), OUT,
# SCENES, LEVELS, THRESHOLDS, CODEBOOKS, CODEBOOK (the default), K (rays per
# pair), SIZE (render width = height), THREADS.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
BUILD="${BUILD:-$ROOT/build}"
OUT="${OUT:-/tmp/eval-2sp}"
SCENES="${SCENES:-spheres /usr/share/assimp/models/PLY/Wuson.ply /usr/share/assimp/models/OBJ/spider.obj}"
LEVELS="${LEVELS:-2 3}"
THRESHOLDS="${THRESHOLDS:-3e-4 3e-3 3e-2}"
CODEBOOKS="${CODEBOOKS:-256 4096 16384}"
CODEBOOK="${CODEBOOK:-4096}"
K="${K:-2}"
SIZE="${SIZE:-150}"
THREADS="${THREADS:-0}"
LFBUILD="$BUILD/server/lfbuild"
LFTOOL="$BUILD/server/lftool"
for t in "$LFBUILD" "$LFTOOL"; do
  [ -x "$t" ] || { echo "eval-2sp: $t not built (BUILD=$BUILD)" >&2; exit 2; }
done
mkdir -p "$OUT"
: > "$OUT/builds.jsonl"
: > "$OUT/renders.jsonl"

# The 8 standard viewpoints (same formula as StandardViewpoints in C++).
VIEWS="$(python3 - <<'EOF'
import math
ay, ax = math.radians(20), math.radians(10)
for i in range(8):
    d = [1 if i & 1 else -1, 1 if i & 2 else -1, 1 if i & 4 else -1]
    n = math.sqrt(3); d = [c / n for c in d]
    d = [math.cos(ay)*d[0] + math.sin(ay)*d[2], d[1], -math.sin(ay)*d[0] + math.cos(ay)*d[2]]
    d = [d[0], math.cos(ax)*d[1] - math.sin(ax)*d[2], math.sin(ax)*d[1] + math.cos(ax)*d[2]]
    print("%.12f,%.12f,%.12f" % tuple(3*c for c in d))
EOF
)"

cam() { echo "--eye $1 --look 0,0,0 --up 0,1,0 --fov 40 --width $SIZE --height $SIZE --threads $THREADS"; }

truth() {  # scene tag
  local v=0
  for eye in $VIEWS; do
    [ -f "$OUT/truth-$2-$v.png" ] || "$LFTOOL" render --scene "$1" $(cam "$eye") --out "$OUT/truth-$2-$v.png" 2>/dev/null
    v=$((v + 1))
  done
}

# render_eval model tag scene-tag kernel levels(-1 = all) -> JSON line per view
render_eval() {
  local v=0 lv=()
  [ "$5" -ge 1 ] && lv=(--levels "$5")
  for eye in $VIEWS; do
    local img="$OUT/r-$2-$4-$5-$v.png"
    local r c
    r=$("$LFTOOL" render "$1" $(cam "$eye") --kernel "$4" "${lv[@]}" --repeat 3 --json --out "$img")
    c=$("$LFTOOL" compare "$img" "$OUT/truth-$3-$v.png" --json)
    echo "{\"model\":\"$2\",\"kernel\":\"$4\",\"levels\":$5,\"view\":$v,\"render\":$r,\"compare\":$c}" >> "$OUT/renders.jsonl"
    v=$((v + 1))
  done
}

# build_eval SCENE TAG LEVEL THRESHOLD CODEBOOK: one model, its build report and
# its renders with both kernels.
build_eval() {
  local scene="$1" tag="$2" L="$3" T="$4" C="$5"
  local name="$tag-L$L-T$T-C$C"
  "$LFBUILD" 2sp --scene "$scene" --max-level "$L" --threshold "$T" --rays-per-pair "$K" \
    --codebook "$C" --threads "$THREADS" --quiet --json -o "$OUT/$name.lfm" |
    sed "s/^{/{\"name\":\"$name\",\"tag\":\"$tag\",/" >> "$OUT/builds.jsonl"
  for kernel in constant linear; do render_eval "$OUT/$name.lfm" "$name" "$tag" "$kernel" -1; done
}

for scene in $SCENES; do
  tag="$(basename "$scene" | sed 's/\..*//')"
  truth "$scene" "$tag"
  for L in $LEVELS; do
    for T in $THRESHOLDS; do build_eval "$scene" "$tag" "$L" "$T" "$CODEBOOK"; done
  done
  # Progressive prefixes of the deepest, middle-threshold model.
  Ls=($LEVELS); Ts=($THRESHOLDS)
  L="${Ls[-1]}"; T="${Ts[$(( ${#Ts[@]} / 2 ))]}"
  name="$tag-L$L-T$T-C$CODEBOOK"
  for k in $(seq 1 "$L"); do render_eval "$OUT/$name.lfm" "$name" "$tag" constant "$k"; done
  # Codebook sizes at that configuration (first scene only: the cost is the VQ training).
  if [ "$scene" = "${SCENES%% *}" ]; then
    for C in $CODEBOOKS; do
      [ "$C" = "$CODEBOOK" ] && continue
      build_eval "$scene" "$tag" "$L" "$T" "$C"
    done
  fi
done

python3 - "$OUT" <<'EOF'
import json, sys, collections
out = sys.argv[1]
builds = [json.loads(l) for l in open(out + "/builds.jsonl")]
renders = [json.loads(l) for l in open(out + "/renders.jsonl")]
agg = collections.defaultdict(list)
for r in renders:
    agg[(r["model"], r["kernel"], r["levels"])].append(r)
def mean(xs): return sum(xs) / len(xs) if xs else float("nan")
def stat(name, kernel, levels=-1):
    rs = agg.get((name, kernel, levels), [])
    return (mean([r["compare"]["psnr_db"] for r in rs]), mean([r["compare"]["ssim"] for r in rs]),
            mean([r["render"]["render_seconds"] for r in rs]))
def mb(b): return "%.2f" % (b / 1e6)
print("| model | level | threshold | codebook | nodes | rays traced | % of uniform | raw_full MB | pure_vq MB | hvq MB | file MB | build s | PSNR const | PSNR linear | SSIM const | SSIM linear | render ms (const/linear) |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
for b in builds:
    pc, sc, tc = stat(b["name"], "constant")
    pl, sl, tl = stat(b["name"], "linear")
    by = b["bytes"]
    print("| %s | %d | %s | %d | %d | %d | %.1f | %s | %s | %s | %s | %.1f | %.2f | %.2f | %.3f | %.3f | %.1f / %.1f |" % (
        b["tag"], b["max_level"], b["threshold"], b["codebook"]["requested"], b["nodes_total"], b["rays_traced"],
        100.0 * b["rays_fraction_of_uniform"], mb(by["raw_full"]), mb(by["pure_vq"]), mb(by["hvq"]), mb(by["file"]),
        b["build_seconds"], pc, pl, sc, sl, 1e3 * tc, 1e3 * tl))
print()
print("Progressive prefixes (constant kernel, mean over the 8 views):")
print()
print("| model | levels used | PSNR dB | SSIM |")
print("|---|---:|---:|---:|")
for (name, kernel, levels), rs in sorted(agg.items()):
    if levels < 1: continue
    print("| %s | %d | %.2f | %.3f |" % (name, levels, mean([r["compare"]["psnr_db"] for r in rs]),
                                      mean([r["compare"]["ssim"] for r in rs])))
EOF
