#!/usr/bin/env bash
# A co-running memory-bound load for the "small caches" measurements of
# benches/BENCHMARKS.md: streams a large buffer on one core while vpr runs
# on the other, so that vpr's working set competes for the shared L3 and
# the memory bus as a flight stack beside it would.
#
# Each pass of `dd` fills a BUF_MB buffer from /dev/zero (a kernel memset
# of the whole buffer) and hands it to /dev/null: BUF_MB of stores per
# pass, far larger than any cache (default 256 MB against a 32 MB L3).
#
# Usage: tools/memload.sh [CPU] [BUF_MB]   (defaults: CPU 1, 256 MB)
#   tools/memload.sh 1 & LOAD=$!
#   taskset -c 0 target/release/vpr --threads 1 eval --detector sift,brisk
#   kill $LOAD
# It runs until killed.
set -euo pipefail
cpu=${1:-1}
mb=${2:-256}
exec taskset -c "$cpu" bash -c "while :; do dd if=/dev/zero of=/dev/null bs=${mb}M count=16 status=none; done"
