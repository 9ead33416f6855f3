#!/usr/bin/python3
"""Markdown table of `lftool eval-session --policy all --json` summaries.

  session_table.py LABEL=DIR/session.json [LABEL=...] > table.md

One row per (label, policy): mean SSIM and PSNR, time to a sustained SSIM of
0.90 / 0.95, the longest recovery back to 0.95, when the stream completed, bytes.
"""
import json
import sys

ORDER = ["whole-file", "breadth-first", "view"]


def ms(v):
    return "never" if v is None else f"{v:.0f}"


def main(argv):
    if not argv:
        raise SystemExit(__doc__)
    print("| run | policy | frames | mean SSIM | mean PSNR dB | SSIM >= 0.90 from (ms) | SSIM >= 0.95 from (ms) "
          "| dips < 0.95 / longest (ms) | complete at (ms) | MB received | link |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for spec in argv:
        label, path = spec.split("=", 1)
        with open(path) as f:
            j = json.load(f)
        runs = [j] if "policy" in j and isinstance(j["policy"], str) else [j[p] for p in ORDER if p in j]
        for r in runs:
            rec = r.get("recovery_ms", {}).get("0.95", {})
            dips = f"{rec.get('dips', 0)} / {rec.get('max_ms', 0):.0f}" + (" (unrecovered)" if rec.get("unrecovered") else "")
            print(f"| {label} | {r['policy']} | {r['frames']} | {r['mean_ssim']:.4f} | {r['mean_psnr_db']:.2f} | "
                  f"{ms(r['time_to_ssim_ms']['0.90'])} | {ms(r['time_to_ssim_ms']['0.95'])} | {dips} | "
                  f"{ms(r.get('complete_ms'))} | {r['bytes_received'] / 1e6:.2f} | {r.get('link', '')} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
