#!/usr/bin/env bash
# Writes the walk-through page of every detector (`vpr stages --html`) on
# one fixture photograph into OUT: OUT/<detector>.html, with its pictures
# and index in OUT/<detector>/. The defaults regenerate the committed pages,
# docs/stages/, from fixtures/images/box.png (paths are given relative to
# the repository, so the pages are byte-identical from any checkout);
# `--check` writes them to a temporary folder instead and fails if they
# differ from docs/stages/ (tests/stages.rs checks the same).
#
#   scripts/make_stage_pages.sh [--check] [OUT] [IMAGE]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
check=0
if [[ "${1:-}" == "--check" ]]; then
    check=1
    shift
fi
out="${1:-docs/stages}"
image="${2:-fixtures/images/box.png}"
cargo build --release --bin vpr
if [[ $check == 1 ]]; then
    committed="$out"
    out="$(mktemp -d)"
    trap 'rm -rf "$out"' EXIT
fi
for detector in orb brisk sift akaze surf; do
    # A page's pictures are replaced as a whole (a stage may drop one).
    rm -rf "${out:?}/$detector" "$out/$detector.html"
    target/release/vpr stages "$image" --detector "$detector" --out "$out" --html >/dev/null
done
if [[ $check == 1 ]]; then
    diff -r "$committed" "$out"
    echo "$committed is up to date"
else
    du -sh "$out"
fi
