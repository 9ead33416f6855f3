#!/usr/bin/python3
"""Plots of the speed/accuracy trade from `lftool eval`'s CSV.

  trade_plots.py --csv DIR/eval.csv --out DIR [--title SCENE] [--prefix NAME-]

Writes, in --out:
  PREFIXpsnr_vs_bytes.png      PSNR against model bytes (full models), both kinds
  PREFIXpsnr_vs_render_ms.png  PSNR against render milliseconds, both kinds
  PREFIXpsnr_vs_stream_ms.png  PSNR against time since connect while streaming
  PREFIXcost_vs_level.png      build time and bytes against nodes created, per level
  PREFIXtrade_table.md         the tables behind the plots (markdown)
Only the Python standard library and Debian's python3-matplotlib.
"""
import argparse
import csv
import math
import os
import re
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

COLORS = {"2sp": "tab:blue", "spp": "tab:orange"}
MARKERS = {"constant": "o", "linear": "s", "linear-small": "^", "linear-large": "D"}


def load(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        sys.exit(f"trade_plots: {path}: no rows")
    need = {"kind", "model", "level", "kernel", "depth_correct", "prefix_level", "full", "bytes", "prefix_bytes",
            "nodes", "build_s", "stream_ms", "render_ms", "psnr_db", "ssim"}
    missing = need - set(rows[0].keys())
    if missing:
        sys.exit(f"trade_plots: {path}: missing columns {sorted(missing)}")
    for r in rows:
        for k in ("bytes", "prefix_bytes", "nodes", "build_s", "stream_ms", "render_ms", "psnr_db", "ssim"):
            r[k] = float(r[k])
        for k in ("level", "prefix_level", "full", "depth_correct"):
            r[k] = int(r[k])
    return rows


def config(r):
    c = r["kernel"]
    if r["depth_correct"]:
        c += "+dc"
        if r.get("tmax"):
            c += f"@{r['tmax']}/{r['tmin']}"
    return c


def pareto(points):
    """Upper-left frontier of (x, y): the best y for at most x."""
    best, out = -math.inf, []
    for x, y in sorted(points):
        if y > best:
            out.append((x, y))
            best = y
    return out


def scatter_by_kind(ax, rows, xkey, xlabel, logx=True):
    for kind in sorted({r["kind"] for r in rows}):
        kr = [r for r in rows if r["kind"] == kind]
        for kern in sorted({r["kernel"] for r in kr}):
            pts = [r for r in kr if r["kernel"] == kern]
            ax.scatter([r[xkey] for r in pts], [r["psnr_db"] for r in pts], c=COLORS.get(kind, "gray"),
                       marker=MARKERS.get(kern, "x"), label=f"{kind} {kern}", alpha=0.8, edgecolors="k",
                       linewidths=0.4)
        front = pareto([(r[xkey], r["psnr_db"]) for r in kr])
        ax.plot([p[0] for p in front], [p[1] for p in front], color=COLORS.get(kind, "gray"), lw=1.2, alpha=0.7)
    if logx:
        ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("PSNR (dB, mean over standard views)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--csv", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--title", default="")
    ap.add_argument("--prefix", default="")
    a = ap.parse_args()
    if not os.path.isfile(a.csv):
        sys.exit(f"trade_plots: {a.csv}: no such file")
    os.makedirs(a.out, exist_ok=True)
    rows = load(a.csv)
    full = [r for r in rows if r["full"]]
    title = f" ({a.title})" if a.title else ""
    out = lambda name: os.path.join(a.out, a.prefix + name)  # noqa: E731

    # PSNR against one cost, a scatter per kind and kernel with its Pareto front.
    for key, xlabel, what in (("bytes", "model bytes", "bytes"),
                              ("render_ms", "render time per frame (ms)", "render time")):
        fig, ax = plt.subplots(figsize=(8.8, 4.4))
        scatter_by_kind(ax, full, key, xlabel)
        ax.set_title(f"PSNR against {what}" + title)
        fig.tight_layout()
        fig.savefig(out(f"psnr_vs_{key}.png"), dpi=110)
        plt.close(fig)

    # Streaming: per model, the first configuration rendered at every prefix.
    fig, ax = plt.subplots(figsize=(8.8, 4.4))
    for model in sorted({r["model"] for r in rows}):
        mr = [r for r in rows if r["model"] == model]
        first = config(mr[0])
        pts = sorted((r["stream_ms"], r["psnr_db"], r["prefix_level"]) for r in mr if config(r) == first)
        if not pts:
            continue
        kind = mr[0]["kind"]
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", ms=4, color=COLORS.get(kind, "gray"),
                alpha=0.4 + 0.6 * (mr[0]["level"] / max(1, max(r["level"] for r in rows))),
                label=f"{model} ({first})")
    ax.set_xscale("log")
    ax.set_xlabel("time since connect (ms, loopback, lfload --decode)")
    ax.set_ylabel("PSNR of the levels held (dB)")
    ax.set_title("PSNR while streaming" + title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(out("psnr_vs_stream_ms.png"), dpi=110)
    plt.close(fig)

    # How cost grows: one point per model.
    models = {}
    for r in full:
        models.setdefault(r["model"], r)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10.4, 4.4))
    # One line per build series: the same parameters but the level.
    series = {}
    for r in models.values():
        series.setdefault(re.sub(r"_L\d+", "", r["model"]), []).append(r)
    for name, ms in sorted(series.items()):
        ms.sort(key=lambda r: r["nodes"])
        kind = ms[0]["kind"]
        for axis, key in ((a1, "build_s"), (a2, "bytes")):
            axis.plot([r["nodes"] for r in ms], [r[key] for r in ms], marker="o", color=COLORS.get(kind, "gray"),
                      label=name, lw=0.8, alpha=0.85)
            for r in ms:
                axis.annotate(f"L{r['level']}", (r["nodes"], r[key]), fontsize=7, xytext=(3, 3),
                              textcoords="offset points")
    for axis, label in ((a1, "build time (s, wall)"), (a2, "model bytes")):
        axis.set_xscale("log")
        axis.set_yscale("log")
        axis.set_xlabel("nodes created (2SP nodes / SPP pencils)")
        axis.set_ylabel(label)
        axis.grid(True, which="both", alpha=0.3)
        axis.legend(fontsize=5, loc="upper left")
    a1.set_title("build time against level" + title)
    a2.set_title("bytes against level" + title)
    fig.tight_layout()
    fig.savefig(out("cost_vs_level.png"), dpi=110)
    plt.close(fig)

    with open(out("trade_table.md"), "w") as f:
        f.write(f"Models{title}: one row per build point (full stream, best configuration)\n\n")
        f.write("| model | kind | level | nodes | bytes | build s | stream ms | best config | PSNR dB | SSIM | render ms |\n")
        f.write("|---|---|---|---|---|---|---|---|---|---|---|\n")
        for m, r0 in sorted(models.items(), key=lambda kv: (kv[1]["kind"], kv[1]["nodes"])):
            best = max((r for r in full if r["model"] == m), key=lambda r: r["psnr_db"])
            f.write(f"| {m} | {r0['kind']} | {r0['level']} | {int(r0['nodes'])} | {int(r0['bytes'])} | "
                    f"{r0['build_s']:.2f} | {r0['stream_ms']:.1f} | {config(best)} | {best['psnr_db']:.2f} | "
                    f"{best['ssim']:.4f} | {best['render_ms']:.1f} |\n")
        f.write(f"\nEvery render configuration (full models){title}\n\n")
        f.write("| model | config | PSNR dB | SSIM | render ms |\n|---|---|---|---|---|\n")
        for r in sorted(full, key=lambda r: (r["model"], config(r))):
            f.write(f"| {r['model']} | {config(r)} | {r['psnr_db']:.2f} | {r['ssim']:.4f} | {r['render_ms']:.1f} |\n")
        f.write(f"\nStreaming prefixes{title}: levels 0..p held, time since connect\n\n")
        f.write("| model | prefix level | bytes held | ms since connect | PSNR dB | SSIM |\n|---|---|---|---|---|---|\n")
        for m in sorted(models):
            mr = [r for r in rows if r["model"] == m]
            first = config(mr[0])
            for r in sorted((r for r in mr if config(r) == first), key=lambda r: r["prefix_level"]):
                f.write(f"| {m} | {r['prefix_level']} | {int(r['prefix_bytes'])} | {r['stream_ms']:.1f} | "
                        f"{r['psnr_db']:.2f} | {r['ssim']:.4f} |\n")
    print("trade_plots: wrote " + ", ".join(
        a.prefix + n for n in ("psnr_vs_bytes.png", "psnr_vs_render_ms.png", "psnr_vs_stream_ms.png",
                               "cost_vs_level.png", "trade_table.md")))


if __name__ == "__main__":
    main()
