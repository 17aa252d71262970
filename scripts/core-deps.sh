#!/usr/bin/env bash
# The flight core's dependencies, checked against an allow-list.
#
# Usage: scripts/core-deps.sh
#
# 1. builds the library without default features (the core a flight
#    computer compiles: image, features, distance, vocab, vlad, index,
#    compact, map, source, error, the localiser);
# 2. lists the distinct crates of its normal dependency tree
#    (`cargo tree --no-default-features -e normal`) and fails, naming them,
#    if any is not in scripts/core-deps.allow, one crate name per line.
#
# A crate that leaves the tree only needs its line removed; one that joins it
# must be added to the allow-list on purpose, in the same commit that says why.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --no-default-features --lib
allow=scripts/core-deps.allow
actual=$(cargo tree --no-default-features -e normal --prefix none --format '{p}' \
    | awk '{print $1}' | sort -u)
extra=$(comm -23 <(echo "$actual") <(grep -v '^#' "$allow" | sort -u))
count=$(echo "$actual" | wc -l)
if [ -n "$extra" ]; then
    echo "core-deps: crates outside $allow:" >&2
    echo "$extra" | sed 's/^/  /' >&2
    exit 1
fi
echo "core-deps: $count distinct crates, all in $allow"
