#!/usr/bin/python3
"""Quality over time of streamed sessions, from `lftool eval-session`'s CSVs.

  session_plot.py --csv view=DIR/view/frames.csv [--csv whole-file=...] --out PNG [--title T]
                  [--trace BANDWIDTH_TRACE]

One figure, time since connecting on x: SSIM of the shown frame (top), PSNR
(second), levels complete (third) and the link's rate from the bandwidth trace
(bottom, from --trace when given, else the CSVs' mbit column); one line per CSV
(policy). A shown frame stays on screen until the next one: lines are steps.
Frames not compared have empty psnr/ssim cells and are skipped in the quality
panels.
Only the Python standard library and Debian's python3-matplotlib.
"""
import argparse
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

COLORS = {"view": "tab:green", "breadth-first": "tab:blue", "whole-file": "tab:red"}


def load(path):
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            rows.append(r)
    if not rows:
        raise SystemExit(f"session_plot.py: {path}: no rows")
    for key in ("t_ms", "ssim", "psnr_db", "levels_complete", "mbit"):
        if key not in rows[0]:
            raise SystemExit(f"session_plot.py: {path}: no column '{key}'")
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--csv", action="append", required=True, help="NAME=PATH, repeatable")
    ap.add_argument("--out", required=True)
    ap.add_argument("--title", default="")
    ap.add_argument("--trace", help="bandwidth trace file (lines 't_ms, mbit')")
    a = ap.parse_args()
    runs = []
    for spec in a.csv:
        if "=" not in spec:
            raise SystemExit(f"session_plot.py: --csv {spec}: expected NAME=PATH")
        name, path = spec.split("=", 1)
        runs.append((name, load(path)))

    fig, axes = plt.subplots(4, 1, figsize=(8, 8.5), sharex=True,
                             gridspec_kw={"height_ratios": [3, 2, 1.3, 1.3]})
    ax_ssim, ax_psnr, ax_lev, ax_bw = axes
    longest = None
    for name, rows in runs:
        color = COLORS.get(name)
        t = [float(r["t_ms"]) / 1000 for r in rows]
        q = [(float(r["t_ms"]) / 1000, float(r["ssim"]), float(r["psnr_db"])) for r in rows if r["ssim"] != ""]
        ax_ssim.step([x[0] for x in q], [x[1] for x in q], where="post", color=color, lw=1.4, label=name)
        ax_psnr.step([x[0] for x in q], [x[2] for x in q], where="post", color=color, lw=1.2, label=name)
        ax_lev.step(t, [int(r["levels_complete"]) for r in rows], where="post", color=color, lw=1.2, label=name)
        if longest is None or t[-1] > float(longest[-1]["t_ms"]) / 1000:
            longest = rows
    for thr in (0.90, 0.95):
        ax_ssim.axhline(thr, color="0.6", lw=0.7, ls="--")
    ax_ssim.set_ylabel("SSIM (shown frame)")
    ax_ssim.legend(loc="lower right", fontsize=8)
    ax_ssim.grid(alpha=0.3)
    ax_psnr.set_ylabel("PSNR (dB)")
    ax_psnr.grid(alpha=0.3)
    ax_lev.set_ylabel("levels\ncomplete")
    ax_lev.grid(alpha=0.3)
    t_end = float(longest[-1]["t_ms"]) / 1000
    if a.trace:
        steps = []
        with open(a.trace) as f:
            for line in f:
                line = line.strip()
                if not line or line.startswith("#"):
                    continue
                t, m = line.replace(",", " ").split()[:2]
                steps.append((float(t) / 1000, float(m)))
        tb = [t for t, _ in steps if t <= t_end] + [t_end]
        mb = [m for t, m in steps if t <= t_end]
        mb.append(mb[-1])
    else:
        tb = [0.0] + [float(r["t_ms"]) / 1000 for r in longest]
        mb = [float(longest[0]["mbit"])] + [float(r["mbit"]) for r in longest]
    ax_bw.step(tb, mb, where="post", color="0.3", lw=1.2)
    ax_bw.set_ylabel("link (Mbit/s)")
    ax_bw.set_ylim(bottom=0)
    ax_bw.set_xlabel("time since connecting (s)")
    ax_bw.grid(alpha=0.3)
    if a.title:
        ax_ssim.set_title(a.title)
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)
    return 0


if __name__ == "__main__":
    sys.exit(main())
