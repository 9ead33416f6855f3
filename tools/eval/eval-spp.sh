#!/usr/bin/env bash
# SPP accuracy, compression and adaptivity, measured against the ground truth
# (the 8 standard viewpoints, PSNR and SSIM), for a built-in scene and two
# assimp test meshes. Prints markdown tables; raw JSON goes to $OUT.
#
#   BUILD_DIR=build ./tools/eval/eval-spp.sh            # defaults sized for a 2-core machine
#   RES=96 VIEW=256 ./tools/eval/eval-spp.sh           # closer to the paper's sizes (much slower)
#
# Per scene: one uniform level-$LEVEL model (plane depth) rendered at levels
# 2..$LEVEL (a level-L render of it is exactly a level-L model: the hierarchy's
# images do not depend on the depth built), with every kernel, with and without
# depth correction, and several --tmax/--tmin; then adaptive models at several
# pencil budgets against the uniform levels.
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${BUILD_DIR:-build}
OUT=${OUT:-eval-spp-out}
RES=${RES:-40}        # texels along each pencil image's longer axis
VIEW=${VIEW:-80}      # width = height of the evaluation views
SS=${SS:-2}           # ground-truth supersampling
LEVEL=${LEVEL:-5}
ZSTD=${ZSTD:-3}
SCENES=${SCENES:-"spheres /usr/share/assimp/models/PLY/Wuson.ply /usr/share/assimp/models/OBJ/spider.obj"}
BUDGETS=${BUDGETS:-"320 640 1280 2560"}
CONFIGS=${CONFIGS:-"constant,constant+dc@64/0.5,constant+dc@16/0.5,constant+dc@256/4,linear-small,linear-small+dc@64/0.5,linear-large,linear-large+dc@64/0.5"}
mkdir -p "$OUT"
LFBUILD="$B/server/lfbuild"
LFTOOL="$B/server/lftool"
[ -x "$LFBUILD" ] && [ -x "$LFTOOL" ] || { echo "eval-spp: build lfbuild and lftool first (BUILD_DIR=$B)" >&2; exit 2; }

levels=$(seq -s, 2 "$LEVEL")
start=$(date +%s)
for scene in $SCENES; do
  tag=$(basename "$scene" | tr -c 'A-Za-z0-9\n' '_')
  mkdir -p "$OUT/truth-$tag"
  echo "== $scene: uniform level $LEVEL, resolution $RES" >&2
  "$LFBUILD" spp --scene "$scene" --level "$LEVEL" --resolution "$RES" --plane depth --zstd-level "$ZSTD" \
    --quiet --json -o "$OUT/$tag-l$LEVEL.lfm" > "$OUT/$tag-build.json"
  "$LFTOOL" model info "$OUT/$tag-l$LEVEL.lfm" --json --no-verify > "$OUT/$tag-info.json"
  "$LFTOOL" render --model "$OUT/$tag-l$LEVEL.lfm" --scene "$scene" --standard-views \
    --width "$VIEW" --height "$VIEW" --supersample "$SS" --levels "$levels" --configs "$CONFIGS" \
    --truth-dir "$OUT/truth-$tag" --json > "$OUT/$tag-eval.json"
  for n in $BUDGETS; do
    echo "== $scene: adaptive, $n pencils" >&2
    "$LFBUILD" spp --scene "$scene" --adaptive --level "$LEVEL" --max-pencils "$n" --resolution "$RES" \
      --plane depth --zstd-level "$ZSTD" --quiet --json -o "$OUT/$tag-a$n.lfm" > "$OUT/$tag-a$n-build.json"
    "$LFTOOL" render --model "$OUT/$tag-a$n.lfm" --scene "$scene" --standard-views \
      --width "$VIEW" --height "$VIEW" --supersample "$SS" --configs constant,constant+dc@64/0.5 \
      --truth-dir "$OUT/truth-$tag" --json > "$OUT/$tag-a$n-eval.json"
    rm -f "$OUT/$tag-a$n.lfm"
  done
  rm -f "$OUT/$tag-l$LEVEL.lfm"
done
end=$(date +%s)

python3 - "$OUT" "$LEVEL" "$RES" "$VIEW" "$BUDGETS" "$((end - start))" $SCENES <<'EOF'
import json, os, sys
out, level, res, view, budgets, secs = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4], sys.argv[5].split(), sys.argv[6]
scenes = sys.argv[7:]
def tag(s):
    return ''.join(c if c.isalnum() else '_' for c in os.path.basename(s))
def load(p):
    with open(os.path.join(out, p)) as f:
        return json.load(f)
print(f"SPP evaluation: pencil images {res} texels (longer axis), views {view}x{view}, 8 standard viewpoints, "
      f"plane depth, {secs} s in total.\n")
print("### Angular error bound per level (degrees)\n")
info = load(tag(scenes[0]) + "-info.json")
bounds = info["params"]["angular_bound_deg"] if "params" in info else info.get("angular_bound_deg")
ev0 = load(tag(scenes[0]) + "-eval.json")
meas = {}
for r in ev0["rows"]:
    meas[r["level"]] = max(meas.get(r["level"], 0), r["max_angle_deg"])
paper = [37.38, 20.91, 10.81, 5.45, 2.73, 1.37, 0.68]
print("| level | pencils | paper | geometry (model header) | measured max angle pixel line / pencil (renders) |")
print("|---|---|---|---|---|")
for l, b in enumerate(bounds or []):
    m = f"{meas[l]:.2f}" if l in meas else "-"
    print(f"| {l} | {20 * 4 ** l} | {paper[l] if l < len(paper) else '-'} | {b:.2f} | {m} |")
for s in scenes:
    t = tag(s)
    ev = load(t + "-eval.json")
    b = load(t + "-build.json")
    print(f"\n### {s}: PSNR dB / SSIM (mean of 8 views), level-{level} model, {b['images']} images\n")
    configs = []
    for r in ev["rows"]:
        if r["config"] not in configs:
            configs.append(r["config"])
    levels = sorted({r["level"] for r in ev["rows"]})
    print("| config | " + " | ".join(f"level {l}" for l in levels) + " | ms/frame (level %d) |" % levels[-1])
    print("|---|" + "---|" * (len(levels) + 1))
    for c in configs:
        cells = []
        ms = 0
        for l in levels:
            r = [x for x in ev["rows"] if x["config"] == c and x["level"] == l][0]
            cells.append(f"{r['psnr_mean']:.2f} / {r['ssim_mean']:.3f}")
            ms = r["render_ms_mean"]
        print(f"| {c} | " + " | ".join(cells) + f" | {ms:.1f} |")
    by = b["bytes"]
    w = by["warp"]
    print(f"\nBytes: raw {by['raw']:,}, file {by['file']:,} ({by['raw'] / by['file']:.1f}:1); images coded alone "
          f"{by['image_predictive']:,}, stored {by['image_stored']:,} (warped-parent residuals save "
          f"{100 * w['saved_fraction']:.1f}% of the child images, {w['residual_layers']} of "
          f"{b['images'] - 20} children use them); stencil {by['stencil']:,}, depth {by['depth']:,}; "
          f"build {b['build_seconds']:.1f} s.")
    # Adaptive vs uniform (constant kernel, no depth correction).
    uni = {r["level"]: r["psnr_mean"] for r in ev["rows"] if r["config"] == "constant"}
    unidc = {r["level"]: r["psnr_mean"] for r in ev["rows"] if r["config"] == "constant+dc@64/0.5"}
    print(f"\n| adaptive budget | leaf pencils | max level | PSNR constant | PSNR constant+dc |")
    print("|---|---|---|---|---|")
    rows = []
    for n in budgets:
        ab = load(f"{t}-a{n}-build.json")
        ae = load(f"{t}-a{n}-eval.json")
        pc = [r for r in ae["rows"] if r["config"] == "constant"][0]["psnr_mean"]
        pd = [r for r in ae["rows"] if r["config"] != "constant"][0]["psnr_mean"]
        rows.append((int(n), ab["leaf_pencils"], pc, pd))
        print(f"| {n} | {ab['leaf_pencils']} | {ab['max_level']} | {pc:.2f} | {pd:.2f} |")
    print("| uniform: " + ", ".join(f"level {l} = {20 * 4 ** l} pencils: {uni[l]:.2f} / {unidc.get(l, 0):.2f}" for l in sorted(uni)) + " | | | | |")
    for l in sorted(uni):
        hit = [r for r in rows if r[2] >= uni[l] - 1e-9]
        if hit:
            best = min(hit, key=lambda r: r[1])
            print(f"\nAdaptive reaches uniform level {l}'s constant-kernel PSNR ({uni[l]:.2f} dB, {20 * 4 ** l} pencils) "
                  f"with {best[1]} pencils ({best[2]:.2f} dB).")
EOF
