#!/bin/sh
# Regenerates fixtures/folder/: a small folder dataset (12 synthetic aerial
# frames of 188×120 as the map, the 15° pass over them as the queries, and
# the queries' ground truth as CSV: the two map frames either side of each,
# 112 strip pixels away) for README's ad-hoc example and the CLI
# tests. Deterministic: the same bytes on every run.
set -eu
cd "$(dirname "$0")/.."
out=fixtures/folder
rm -rf "$out"
cargo run --release --example export_synthetic -- "$out" \
    --half-size --shrink 2 --frames 12 --angle 15 --match-radius 150 --no-training
