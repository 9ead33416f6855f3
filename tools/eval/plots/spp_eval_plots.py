#!/usr/bin/python3
"""Tables and the PSNR-against-bytes plot of tools/eval/eval-spp-paper.sh.

  spp_eval_plots.py --rows WORK/rows --out DIR [--prefix spp-eval] [--title TEXT]

Reads every NAME.build.json (lfbuild spp --json), NAME.eval.json (lftool render
--standard-views --json) and NAME.wall.json (the script's wall times) in --rows
and writes, in --out:
  PREFIX.csv                 one line per model x render configuration
  PREFIX-table.md            per model: bytes, build time, PSNR / SSIM per configuration;
                             render ms per configuration
  PREFIX-psnr_vs_bytes.png   PSNR against file bytes, one panel per scene
Only the Python standard library and Debian's python3-matplotlib.
"""
import argparse
import csv
import glob
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

FIELDS = ["scene", "level", "texel_samples", "coding", "target_psnr", "images", "bytes_file", "bytes_colour",
          "bytes_stencil", "bytes_depth", "build_s", "build_wall_s", "render_wall_s", "load_avg", "date", "config",
          "kernel", "depth_correct", "psnr_db", "psnr_min_db", "ssim", "render_ms", "view"]


def short_scene(s):
    return os.path.splitext(os.path.basename(s))[0]


def load_rows(d):
    rows = []
    for wall_path in sorted(glob.glob(os.path.join(d, "*.wall.json"))):
        base = wall_path[: -len(".wall.json")]
        try:
            with open(wall_path) as f:
                wall = json.load(f)
            with open(base + ".build.json") as f:
                build = json.load(f)
            with open(base + ".eval.json") as f:
                ev = json.load(f)
        except (OSError, json.JSONDecodeError) as e:
            sys.exit(f"spp_eval_plots: {base}: {e}")
        by = build["bytes"]
        for r in ev["rows"]:
            rows.append({
                "scene": short_scene(wall["scene"]), "level": wall["level"], "texel_samples": wall["texel_samples"],
                "coding": wall["coding"], "target_psnr": build.get("target_psnr", 0), "images": build["images"],
                "bytes_file": by["file"], "bytes_colour": by["image_stored"], "bytes_stencil": by["stencil"],
                "bytes_depth": by["depth"], "build_s": round(build["build_seconds"], 2),
                "build_wall_s": round(float(wall["build_wall_s"]), 2),
                "render_wall_s": round(float(wall["render_wall_s"]), 2), "load_avg": wall["load_avg"],
                "date": wall["date"], "config": r["config"], "kernel": r["kernel"],
                "depth_correct": int(bool(r["depth_correct"])), "psnr_db": round(r["psnr_mean"], 3),
                "psnr_min_db": round(r["psnr_min"], 3), "ssim": round(r["ssim_mean"], 4),
                "render_ms": round(r["render_ms_mean"], 2), "view": f"{ev['width']}x{ev['height']}"})
    if not rows:
        sys.exit(f"spp_eval_plots: no measured rows in {d}")
    return rows


def model_key(r):
    coding_order = 0 if r["coding"] == "lossless" else 1
    return (r["scene"], r["level"], coding_order, r["coding"], r["texel_samples"])


def models(rows):
    out = {}
    for r in rows:
        out.setdefault(model_key(r), []).append(r)
    return [out[k] for k in sorted(out)]


def write_csv(rows, path):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        for m in models(rows):
            for r in m:
                w.writerow(r)


def write_table(rows, path, title):
    ms = models(rows)
    configs = []
    for r in rows:
        if r["config"] not in configs:
            configs.append(r["config"])
    with open(path, "w") as f:
        f.write(f"{title}: PSNR dB / SSIM, mean of the 8 standard views\n\n")
        f.write("| scene | level | K | coding | images | file MB | colour / stencil / depth MB | build s (wall) | "
                + " | ".join(configs) + " |\n")
        f.write("|---|---:|---:|---|---:|---:|---|---:|" + "---|" * len(configs) + "\n")
        for m in ms:
            r0 = m[0]
            by = {r["config"]: r for r in m}
            cells = [f"{by[c]['psnr_db']:.2f} / {by[c]['ssim']:.3f}" if c in by else "-" for c in configs]
            f.write(f"| {r0['scene']} | {r0['level']} | {r0['texel_samples']} | {r0['coding']} | {r0['images']:,} | "
                    f"{r0['bytes_file'] / 1e6:.2f} | {r0['bytes_colour'] / 1e6:.2f} / {r0['bytes_stencil'] / 1e6:.2f} / "
                    f"{r0['bytes_depth'] / 1e6:.2f} | {r0['build_s']:.1f} ({r0['build_wall_s']:.0f}) | "
                    + " | ".join(cells) + " |\n")
        views = ", ".join(sorted({r["view"] for r in rows}))
        f.write(f"\nRender ms per {views} frame (mean of 8 views, lftool render, all cores of the shared machine), "
                "wall time of the 8 x configs renders + ground truth, load average at the end of the row\n\n")
        f.write("| scene | level | K | coding | " + " | ".join(configs) + " | renders wall s | load avg | date |\n")
        f.write("|---|---:|---:|---|" + "---:|" * len(configs) + "---:|---|---|\n")
        for m in ms:
            r0 = m[0]
            by = {r["config"]: r for r in m}
            cells = [f"{by[c]['render_ms']:.1f}" if c in by else "-" for c in configs]
            f.write(f"| {r0['scene']} | {r0['level']} | {r0['texel_samples']} | {r0['coding']} | " + " | ".join(cells)
                    + f" | {r0['render_wall_s']:.0f} | {r0['load_avg']} | {r0['date']} |\n")


PLOT_CONFIGS = [("constant", "tab:blue"), ("constant+dc@64/0.5", "tab:cyan"), ("linear-large", "tab:red"),
                ("linear-large+dc@64/0.5", "tab:orange")]
K_MARKERS = {1: "o", 2: "s", 3: "D", 4: "^"}


def plot(rows, path, title):
    scenes = sorted({r["scene"] for r in rows})
    n = len(scenes)
    cols = min(n, 2)
    fig, axes = plt.subplots((n + cols - 1) // cols, cols, figsize=(6.4 * cols, 4.6 * ((n + cols - 1) // cols)),
                             squeeze=False)
    for ax, scene in zip(axes.flat, scenes):
        sr = [r for r in rows if r["scene"] == scene]
        for config, colour in PLOT_CONFIGS:
            cr = [r for r in sr if r["config"] == config]
            if not cr:
                continue
            # One line per (level, K): lossless and the rate targets, by bytes.
            for level in sorted({r["level"] for r in cr}):
                for k in sorted({r["texel_samples"] for r in cr}):
                    pts = sorted((r["bytes_file"], r["psnr_db"]) for r in cr if r["level"] == level
                                 and r["texel_samples"] == k)
                    if len(pts) > 1:
                        ax.plot([p[0] for p in pts], [p[1] for p in pts], color=colour, lw=1, alpha=0.6,
                                ls="-" if k == 1 else "--")
            for k in sorted({r["texel_samples"] for r in cr}):
                kr = [r for r in cr if r["texel_samples"] == k]
                filled = [r for r in kr if r["coding"] == "lossless"]
                lossy = [r for r in kr if r["coding"] != "lossless"]
                m = K_MARKERS.get(k, "x")
                if filled:
                    ax.scatter([r["bytes_file"] for r in filled], [r["psnr_db"] for r in filled], color=colour,
                               marker=m, edgecolors="k", linewidths=0.4)
                if lossy:
                    ax.scatter([r["bytes_file"] for r in lossy], [r["psnr_db"] for r in lossy], facecolors="none",
                               edgecolors=colour, marker=m)
            for r in cr:
                if config == "constant":
                    ax.annotate(f"L{r['level']}" + ("" if r["coding"] == "lossless" else f" {r['coding'][1:]}dB"),
                                (r["bytes_file"], r["psnr_db"]), fontsize=6, xytext=(3, -8),
                                textcoords="offset points")
        ax.set_xscale("log")
        ax.set_xlabel("model file bytes")
        ax.set_ylabel("PSNR dB (mean of 8 views)")
        ax.set_title(scene)
        ax.grid(True, which="both", alpha=0.3)
        handles = [Line2D([], [], color=c, lw=2, label=name) for name, c in PLOT_CONFIGS
                   if any(r["config"] == name for r in sr)]
        for k in sorted({r["texel_samples"] for r in sr}):
            handles.append(Line2D([], [], color="gray", marker=K_MARKERS.get(k, "x"), ls="none",
                                  label=f"K={k} ({k}x{k} rays/texel)"))
        handles.append(Line2D([], [], color="gray", marker="o", ls="none", label="lossless"))
        handles.append(Line2D([], [], color="gray", marker="o", mfc="none", ls="none", label="--target-psnr"))
        ax.legend(handles=handles, fontsize=7, loc="best")
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rows", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--prefix", default="spp-eval")
    ap.add_argument("--title", default="SPP")
    a = ap.parse_args()
    rows = load_rows(a.rows)
    os.makedirs(a.out, exist_ok=True)
    base = os.path.join(a.out, a.prefix)
    write_csv(rows, base + ".csv")
    write_table(rows, base + "-table.md", a.title)
    plot(rows, base + "-psnr_vs_bytes.png", a.title)
    print(f"spp_eval_plots: {len(models(rows))} models, {len(rows)} rows -> {base}.csv, {base}-table.md, "
          f"{base}-psnr_vs_bytes.png", file=sys.stderr)


if __name__ == "__main__":
    main()
