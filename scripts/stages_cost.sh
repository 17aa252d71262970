#!/usr/bin/env bash
# The stage capture costs the normal path nothing: runs tests/stages_cost.rs
# (allocations and bytes of one `detect_and_compute` per detector on
# box.png, one thread) in a build with the `stages` feature (the default)
# and in one without (`--no-default-features`), and fails if the figures
# differ. With valgrind installed it also counts the instructions executed
# inside `Detector::detect_and_compute` in both builds (callgrind's
# `Collected`, deterministic, unaffected by load) and prints them side by
# side: the taps are compile-time constants, so what differs is only how
# the compiler laid out and inlined the two builds.
#
#   scripts/stages_cost.sh
set -euo pipefail
cd "$(dirname "$0")/.."
detectors="orb brisk sift akaze surf"
declare -A bin
for build in stages core; do
    flags=()
    [[ $build == core ]] && flags=(--no-default-features)
    cargo test --release "${flags[@]}" --test stages_cost --no-run 2>/dev/null
    bin[$build]="$(cargo test --release "${flags[@]}" --test stages_cost --no-run --message-format=json 2>/dev/null |
        sed -n 's/.*"executable":"\([^"]*stages_cost[^"]*\)".*/\1/p' | tail -1)"
    "${bin[$build]}" --test-threads=1 --nocapture 2>/dev/null | grep -o 'stages-cost [a-z]*: [0-9]* allocations, [0-9]* bytes' | sort >"target/stages_cost_$build.txt"
done
echo "allocations per detect_and_compute (with stages | without):"
paste -d'|' target/stages_cost_stages.txt target/stages_cost_core.txt
diff target/stages_cost_stages.txt target/stages_cost_core.txt
echo "allocations identical"
if command -v valgrind >/dev/null; then
    echo "instructions inside Detector::detect_and_compute, 4 calls a test (valgrind callgrind; with stages, without):"
    for d in $detectors; do
        row="$d"
        for build in stages core; do
            n="$(valgrind --tool=callgrind --callgrind-out-file=/dev/null \
                "--toggle-collect=<vpr::features::*::* as vpr::features::Detector>::detect_and_compute" "${bin[$build]}" \
                --exact "${d}_allocates_the_same_every_run" --test-threads=1 2>&1 |
                sed -n 's/.*Collected : \([0-9]*\).*/\1/p')"
            row="$row $n"
        done
        echo "$row"
    done
fi
