#!/usr/bin/python3
"""How the server holds as clients grow: for each client count, a fresh lfserve
(port 0, metrics on port 0) serves one small model and lfload connects that many
clients, ramped at a fixed arrival rate, holds them open, and reports times to
first level and the server's CPU and memory (from /proc/<pid>).

  load_scale.py --lfserve BIN --lfload BIN --model-file M.lfm --out DIR \
                [--clients 100,1000,5000] [--rate 1000] [--hold 3] [--prefix NAME-] [--nice N]

Writes DIR/PREFIXload_N.json per count, DIR/PREFIXload_scale.png (server CPU,
RSS per client and p99 time to first level against clients) and
DIR/PREFIXload_table.md.
"""
import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def boost(pid, nice):
    """Gives the process (alone in its session, so its own autogroup) the autogroup
    nice value: with CONFIG_SCHED_AUTOGROUP, plain nice(1) only ranks tasks inside
    one session, so it cannot lift a measurement above other sessions' builds."""
    if not nice:
        return
    try:
        with open(f"/proc/{pid}/autogroup", "w") as f:
            f.write(str(nice))
    except OSError as e:
        print(f"load_scale: cannot set the autogroup nice of {pid}: {e}", file=sys.stderr)


def start_server(lfserve, models, clients, nice, log):
    cmd = [lfserve, "--listen", "127.0.0.1:0", "--models", models, "--metrics-listen", "127.0.0.1:0",
           "--log-level", "warn", "--max-clients", str(clients + 100),
           "--max-connections-per-address", str(clients + 100)]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=log, text=True, start_new_session=True)
    boost(p.pid, nice)
    addr = metrics = None
    deadline = time.time() + 20
    while time.time() < deadline:
        line = p.stdout.readline()
        if not line:
            break
        if line.startswith("metrics on "):
            metrics = line.split()[-1]
        if line.startswith("listening on "):
            addr = line.split()[-1]
            break
    if not addr or not metrics:
        p.kill()
        sys.exit("load_scale: lfserve did not start (see its log)")
    return p, addr, metrics


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--lfserve", required=True)
    ap.add_argument("--lfload", required=True)
    ap.add_argument("--model-file", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--clients", default="100,1000,5000")
    ap.add_argument("--rate", type=float, default=1000.0, help="client arrivals per second (ramp-up = N / rate)")
    ap.add_argument("--hold", type=float, default=3.0, help="seconds the clients stay connected after the ramp")
    ap.add_argument("--prefix", default="")
    ap.add_argument("--nice", type=int, default=0,
                    help="run lfserve and lfload each in its own session with autogroup nice N (-20..19; < 0 needs root)")
    ap.add_argument("--repeats", type=int, default=1, help="runs per count (fresh server each); the plot shows "
                    "the median run by p99 time to first level, with the others as error bars")
    ap.add_argument("--plot-only", action="store_true", help="redraw from the JSON files already in --out")
    ap.add_argument("--extra", default="", help="extra lfload flags, e.g. '--decode --view-updates 10'")
    a = ap.parse_args()
    for b in (a.lfserve, a.lfload):
        if not os.access(b, os.X_OK):
            sys.exit(f"load_scale: {b}: not an executable")
    if not os.path.isfile(a.model_file):
        sys.exit(f"load_scale: {a.model_file}: no such file")
    os.makedirs(a.out, exist_ok=True)
    counts = [int(x) for x in a.clients.split(",") if x]
    tmp = tempfile.mkdtemp(prefix="load_scale.")
    models = os.path.join(tmp, "models")
    os.makedirs(models)
    name = "small"
    shutil.copy(a.model_file, os.path.join(models, name + ".lfm"))
    runs = {}
    if a.plot_only:
        for n in counts:
            for rep in range(a.repeats):
                with open(os.path.join(a.out, f"{a.prefix}load_{n}_{rep}.json")) as f:
                    runs.setdefault(n, []).append(json.load(f))
    try:
        for n, rep in ([] if a.plot_only else [(n, k) for n in counts for k in range(a.repeats)]):
            ramp = n / a.rate
            with open(os.path.join(a.out, f"{a.prefix}lfserve_{n}_{rep}.log"), "w") as log:
                srv, addr, metrics = start_server(a.lfserve, models, n, a.nice, log)
                try:
                    time.sleep(0.3)
                    cmd = [a.lfload, "--connect", addr, "--model", name, "--clients", str(n), "--ramp-up", str(ramp),
                           "--hold", "--duration", str(ramp + a.hold), "--metrics-url", f"http://{metrics}/metrics",
                           "--server-pid", str(srv.pid), "--sample-ms", "100", "--json"] + a.extra.split()
                    lp = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                          start_new_session=True)
                    boost(lp.pid, a.nice)
                    out, err = lp.communicate()
                    r = subprocess.CompletedProcess(cmd, lp.returncode, out, err)
                    if not r.stdout.strip():
                        sys.exit(f"load_scale: lfload failed for {n} clients: {r.stderr.strip()}")
                    j = json.loads(r.stdout)
                    j["command"] = " ".join(cmd)
                    j["autogroup_nice"] = a.nice
                    with open(os.path.join(a.out, f"{a.prefix}load_{n}_{rep}.json"), "w") as f:
                        json.dump(j, f, indent=1)
                    runs.setdefault(n, []).append(j)
                    s = j.get("server", {})
                    print(f"load_scale: {n} clients (run {rep + 1}/{a.repeats}): completed {j['completed']}, errors {j['errors']}, "
                          f"ttfl p99 {j['ttfl_ms']['p99']:.1f} ms, server cpu {s.get('cpu_seconds')} s, "
                          f"rss/client {s.get('rss_per_client_bytes')} B", flush=True)
                finally:
                    srv.send_signal(signal.SIGTERM)
                    try:
                        srv.wait(10)
                    except subprocess.TimeoutExpired:
                        srv.kill()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    # Per count, the median run by p99 time to first level.
    results = []
    for n in counts:
        rs = sorted(runs[n], key=lambda j: j["ttfl_ms"]["p99"])
        results.append(rs[len(rs) // 2])
    xs = [j["clients"] for j in results]
    srv = [j.get("server", {}) for j in results]
    lo = [min(j["ttfl_ms"]["p99"] for j in runs[n]) for n in counts]
    hi = [max(j["ttfl_ms"]["p99"] for j in runs[n]) for n in counts]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8))
    axes[0].plot(xs, [s.get("cpu_seconds", 0) for s in srv], marker="o")
    axes[0].set_ylabel("server CPU seconds for the run")
    axes[1].plot(xs, [s.get("rss_per_client_bytes", 0) / 1024 for s in srv], marker="o", label="(peak - idle) / clients")
    axes[1].set_ylabel("server RSS per client (KiB)")
    axes[1].set_ylim(0, 1.3 * max(s.get("rss_per_client_bytes", 0) / 1024 for s in srv) + 1)
    ax1b = axes[1].twinx()
    ax1b.plot(xs, [s.get("rss_bytes_peak", 0) / 2**20 for s in srv], marker="s", color="tab:gray", label="peak RSS")
    ax1b.set_ylabel("server peak RSS (MiB, grey)")
    ax1b.set_ylim(0, 1.3 * max(s.get("rss_bytes_peak", 0) / 2**20 for s in srv) + 1)
    p99 = [j["ttfl_ms"]["p99"] for j in results]
    axes[2].errorbar(xs, p99, yerr=[[m - l for m, l in zip(p99, lo)], [h - m for m, h in zip(p99, hi)]],
                     marker="o", capsize=3, label=f"p99 (median of {a.repeats} runs, bars: min..max)")
    axes[2].plot(xs, [j["ttfl_ms"]["p50"] for j in results], marker="s", label="p50")
    axes[2].axhline(200, color="red", lw=0.8, ls="--", label="200 ms target")
    axes[2].set_ylabel("time to first level (ms)")
    axes[2].legend(fontsize=8)
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xlabel("concurrent clients")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_title("server CPU")
    axes[1].set_title("server memory")
    axes[2].set_title("time to first level")
    fig.suptitle(f"lfserve under lfload (arrivals {a.rate:g}/s, held {a.hold:g} s)", fontsize=10)
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, f"{a.prefix}load_scale.png"), dpi=110)
    plt.close(fig)

    with open(os.path.join(a.out, f"{a.prefix}load_table.md"), "w") as f:
        f.write("| clients | run | completed | errors | peak open | TTFL p50 ms | TTFL p99 ms | TTC p99 ms | "
                "server CPU s | server CPU % | RSS idle MiB | RSS peak MiB | RSS/client B | MB/s |\n")
        f.write("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n")
        for n in counts:
            for k, j in enumerate(runs[n]):
                s = j.get("server", {})
                mark = " (median)" if j is results[counts.index(n)] else ""
                f.write(f"| {j['clients']} | {k + 1}{mark} | {j['completed']} | {j['errors']} | {j['peak_open_connections']} | "
                        f"{j['ttfl_ms']['p50']:.1f} | {j['ttfl_ms']['p99']:.1f} | {j['ttc_ms']['p99']:.1f} | "
                        f"{s.get('cpu_seconds', 0):.2f} | {s.get('cpu_percent', 0):.0f} | "
                        f"{s.get('rss_bytes_before', 0) / 2**20:.1f} | {s.get('rss_bytes_peak', 0) / 2**20:.1f} | "
                        f"{s.get('rss_per_client_bytes', 0):.0f} | {j['throughput_mbps'] / 8:.1f} |\n")
    with open(os.path.join(a.out, f"{a.prefix}load_table.md"), "a") as f:
        f.write("\nCommand of the last run of each count:\n\n")
        for n in counts:
            f.write(f"    {runs[n][-1]['command']}\n")
    print(f"load_scale: wrote {a.prefix}load_scale.png, {a.prefix}load_table.md")


if __name__ == "__main__":
    main()
