#!/usr/bin/env bash
# Writes the walk-through pages of every detector `vpr stages` covers, on
# one fixture photograph, into OUT (default target/stages): OUT/<detector>.html
# with its pictures and index in OUT/<detector>/. The pages are generated,
# not committed (tens of MB of pictures); docs/stages.md describes them.
#
#   scripts/make_stage_pages.sh [OUT] [IMAGE]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out="${1:-$root/target/stages}"
image="${2:-$root/fixtures/images/graf1.png}"
cargo build --release --manifest-path "$root/Cargo.toml" --bin vpr
for detector in orb sift akaze surf; do
    "$root/target/release/vpr" stages "$image" --detector "$detector" --out "$out" --html
done
