#!/usr/bin/env bash
# Regenerates the camera traces of this directory with lftrace (built by
# deploy/build.sh, or `cmake --build build --target lftrace`):
#   tools/eval/traces/generate.sh            # uses build/client/lfview/lftrace
#   LFTRACE=/path/to/lftrace tools/eval/traces/generate.sh
# What each trace does: client/lfview/camera_trace_gen.h and docs/viewer.md.
set -euo pipefail
cd "$(dirname "$0")"
LFTRACE=${LFTRACE:-../../../build/client/lfview/lftrace}
for kind in slow-orbit close-inspect head-turns; do
  "$LFTRACE" generate "$kind" -o "$kind.jsonl"
  "$LFTRACE" check "$kind.jsonl"
done
