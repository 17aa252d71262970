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
#    if any is not in scripts/core-deps.allow, one crate name per line;
# 3. documents the core alone with rustdoc warnings as errors (its docs must
#    not lean on the tooling);
# 4. builds examples/flight.rs on the core alone and runs it on the fixture
#    photographs (dictionary, map and frames all from fixtures/images): every
#    textured frame must find itself first.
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
RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --no-default-features
cargo build --release --no-default-features --example flight
imgs=fixtures/images
out=$(target/release/examples/flight orb "$imgs" "$imgs" "$imgs")
echo "$out"
# blank.png has no keypoints; every other frame is in the map.
wrong=$(echo "$out" | awk '$2 != "no" && $1 != $2')
if [ -n "$wrong" ]; then
    echo "core-deps: frames not localised to themselves:" >&2
    echo "$wrong" >&2
    exit 1
fi
echo "core-deps: the core-only flight example localised every frame to itself"
