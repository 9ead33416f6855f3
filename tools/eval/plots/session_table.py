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


def from_csv(r):
    """first_frame_ms and the time-weighted SSIM from the per-frame CSV, for
    summaries written without them."""
    import csv
    rows = list(csv.DictReader(open(r["csv"])))
    q = [(float(x["t_ms"]), float(x["ssim"])) for x in rows if x["ssim"] != ""]
    end = max(float(rows[-1]["t_ms"]), 0.0)
    tot = sum_ = 0.0
    for i, (t, v) in enumerate(q):
        until = q[i + 1][0] if i + 1 < len(q) else end
        tot += max(0.0, until - t)
        sum_ += v * max(0.0, until - t)
    r.setdefault("first_frame_ms", float(rows[0]["t_ms"]))
    r.setdefault("mean_ssim_time_weighted", sum_ / tot if tot > 0 else None)


def main(argv):
    if not argv:
        raise SystemExit(__doc__)
    print("| run | policy | frames | first frame (ms) | mean SSIM | time-weighted SSIM | mean PSNR dB | SSIM >= 0.90 from (ms) | SSIM >= 0.95 from (ms) "
          "| dips < 0.95 / longest (ms) | complete at (ms) | MB received | link |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for spec in argv:
        label, path = spec.split("=", 1)
        with open(path) as f:
            j = json.load(f)
        runs = [j] if "policy" in j and isinstance(j["policy"], str) else [j[p] for p in ORDER if p in j]
        for r in runs:
            if "first_frame_ms" not in r:
                from_csv(r)
            rec = r.get("recovery_ms", {}).get("0.95", {})
            dips = f"{rec.get('dips', 0)} / {rec.get('max_ms', 0):.0f}" + (" (unrecovered)" if rec.get("unrecovered") else "")
            tw = r.get("mean_ssim_time_weighted")
            tw = "" if tw is None else f"{tw:.4f}"
            print(f"| {label} | {r['policy']} | {r['frames']} | {ms(r.get('first_frame_ms'))} | {r['mean_ssim']:.4f} | "
                  f"{tw} | {r['mean_psnr_db']:.2f} | "
                  f"{ms(r['time_to_ssim_ms']['0.90'])} | {ms(r['time_to_ssim_ms']['0.95'])} | {dips} | "
                  f"{ms(r.get('complete_ms'))} | {r['bytes_received'] / 1e6:.2f} | {r.get('link', '')} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
