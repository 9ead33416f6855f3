#!/usr/bin/env python3
"""Checks one lfload --json report of the fleet tests (fleet_test.sh,
link_fault_test.sh): every stream completed with no error, each chunk received
once per stream and verified byte for byte against the served file.

usage: check_lfload.py REPORT NAME CLIENTS CHUNKS_PER_STREAM LFLOAD_EXIT WALL_S [TIMES_FILE]
Prints a summary line (appended to TIMES_FILE when given); exits 1 naming what failed."""
import json
import sys

path, name = sys.argv[1], sys.argv[2]
clients, chunks, rc, wall = int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]), float(sys.argv[6])
times = sys.argv[7] if len(sys.argv) > 7 else ""
j = json.load(open(path))
line = (f"{name}: lfload exit {rc}, {j['completed']}/{clients} completed, {j['errors']} errors, "
        f"{j['unfinished']} unfinished, {j['reconnects']} reconnects ({j['streams_reconnected']} streams), "
        f"{j['chunks']} chunks ({j['verified_chunks']} verified), ttc p50 {j['ttc_ms']['p50']:.0f} ms "
        f"p99 {j['ttc_ms']['p99']:.0f} ms max {j['ttc_ms']['max']:.0f} ms, active {j['active_s']} s, wall {wall:.2f} s")
print(line)
if times:
    open(times, "a").write(line + "\n")
for k, v in list(j["reconnect_kinds"].items())[:3]:
    print(f"  reconnect x{v}: {k}")
for k, v in j["error_kinds"].items():
    print(f"  error x{v}: {k}")
bad = []
if rc != 0:
    bad.append(f"lfload exit {rc}")
if j["completed"] != clients or j["errors"] or j["unfinished"]:
    bad.append("not every stream completed")
# Each chunk once per stream (lfload fails a stream on a second copy) and each identical to the file.
if j["chunks"] != clients * chunks:
    bad.append(f"{j['chunks']} chunks received, {clients * chunks} expected")
if j["verified_chunks"] != clients * chunks:
    bad.append(f"{j['verified_chunks']} of {clients * chunks} chunks verified")
if bad:
    print("FAIL:", "; ".join(bad))
    sys.exit(1)
