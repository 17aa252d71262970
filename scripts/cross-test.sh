#!/usr/bin/env bash
# Cross-compile vpr for ARM flight computers, run its test suite under
# qemu-user emulation, and prove that ARM computes byte-for-byte the same
# outputs as x86_64.
#
# Usage: scripts/cross-test.sh [--build-only] [aarch64|armv7|all]   (default: aarch64)
#
# --build-only runs steps 1-3 only: the static binaries for the flight
# computer, in target/cross/dist/vpr-<triple>[-stripped].
#
# Steps, per target (each fails loudly; the script exits non-zero on the
# first failing step, or after the comparisons with every difference listed):
#   1. install   Debian packages, apt only, idempotent (skipped when present):
#                the target's dpkg architecture, Debian's rustc-web/cargo-web
#                with the target's std (libstd-rust-web-dev:ARCH), the gcc
#                cross linker with the target's libc, and qemu-user from
#                <codename>-backports (added on the mirror apt already uses).
#                Needs root (or password-less sudo); prints what is missing
#                otherwise.
#   2. no C      no crate in `cargo tree --target T` may compile C/C++: no C
#                build helper (cc, cmake, bindgen, pkg-config, ...) and no
#                build script with C/C++/assembly sources beside it. Names are
#                not the test (libbz2-rs-sys is pure Rust): the flight
#                computer has no C toolchain and vpr must not need one.
#   3. build     statically linked (-C target-feature=+crt-static:
#                dynamically linked binaries hang in pthread_create under
#                qemu-user), with Debian's /usr/bin/cargo and /usr/bin/rustc
#                (rustup's toolchain, first on PATH, has no ARM std), into
#                target/cross so the native build is left alone. With
#                --build-only: the release `vpr` binary alone. Otherwise one
#                `cargo test --release --no-run` of the target's test set
#                (below), whose `vpr` (the binary the integration tests run)
#                is also the one steps 5-7 compare: the dependencies are
#                built once, not once for the release binary and again with
#                the dev-dependencies' features. Copies are kept in
#                target/cross/dist/vpr-<target> (and a stripped one).
#   4. test      the target's test set under qemu, with VPR_REDUCED selecting
#                the reduced workloads (see below):
#                aarch64  `cargo test --release`: every test file, unit,
#                         property and doc tests.
#                armv7    the 32-bit set (THIRTY_TWO_BIT_TESTS below): what
#                         armv7 adds over aarch64 is 32-bit arithmetic (usize
#                         sizes from input) and the same output bits from a
#                         32-bit build, so it runs every unit and property
#                         test (the 32-bit audit's among them), every OpenCV
#                         parity and stage test, and the file-format tests;
#                         CLI, threading, invariance, report and doc tests,
#                         target-independent code, run on aarch64 and x86_64.
#                VPR_CROSS_TESTS=full (or 32bit) picks the set for any target.
#   5. features  `vpr features IMAGE --detector D --json OUT` for every
#                fixtures/images/*.png (under VPR_REDUCED=1, the default:
#                aero1 graf1 box blank tiny24 noise) and every detector
#                (orb brisk akaze sift surf fast agast), on the emulated ARM
#                binary and on the native x86_64 binary (built with the same
#                toolchain and flags, into target/cross): the JSON must be
#                identical byte for byte. Every difference is reported with its
#                image and detector.
#   6. eval      one `vpr eval --json` run on a small synthetic dataset
#                generated here (lateral flight over a strip of fixture
#                photographs), ARM against x86_64, identical apart from the
#                `timing_ms` fields.
#   7. localise  `vpr localise --jsonl` of that dataset's queries against one
#                map built natively (ORB, verification and sequence matching),
#                ARM against x86_64, identical apart from `timing_ms`.
#   Timings and binary sizes are printed at the end and written to
#   target/cross/summary-<target>.txt.
#
# Environment:
#   VPR_REDUCED   Reduced test workloads for slow (emulated) runs. The script
#                 exports VPR_REDUCED=1 for step 4 unless it is already set;
#                 VPR_REDUCED=0 runs the full workloads under emulation.
#                 Meaning, for tests: when VPR_REDUCED=1, a test whose cost
#                 grows with its data set runs a smaller data set with the same
#                 assertions and thresholds: parity tests check a documented
#                 subset of the fixture images (at least one textured
#                 640x480 photograph plus the edge cases blank/tiny24/noise),
#                 pipeline and CLI end-to-end tests use a
#                 smaller synthetic dataset (fewer frames, half size, fewer
#                 words), and property tests with proptest's default
#                 configuration draw 64 cases instead of 256 (PROPTEST_CASES,
#                 unless already set; the native run draws all 256, and the
#                 emulated run is there to show the same bits on ARM). No
#                 test is skipped and no tolerance changes.
#                 Unset, empty or 0 means full workloads.
#   VPR_TEST_RUNNER  Set by the script for step 4 to the qemu binary
#                 (qemu-aarch64 / qemu-arm). qemu-user cannot exec a binary of
#                 the emulated architecture by itself (that needs binfmt_misc,
#                 which containers and CI runners rarely have): a test that
#                 runs the `vpr` binary (env!("CARGO_BIN_EXE_vpr")) must start
#                 it as `$VPR_TEST_RUNNER <exe> args…` when the variable is set
#                 and non-empty, and as `<exe> args…` otherwise.
#   VPR_CROSS_TARGET_DIR  cargo target dir for cross builds (default target/cross).
#   VPR_NATIVE_BIN  an x86_64 `vpr` to compare against instead of building one
#                 with Debian's toolchain (saves a release build, e.g. CI's
#                 target/release/vpr; then a difference may also come from the
#                 other compiler version).
#
#   VPR_CROSS_TESTS  full: `cargo test --release` (the aarch64 default);
#                 32bit: THIRTY_TWO_BIT_TESTS (the armv7 default).
#
# .ci/run calls `VPR_NATIVE_BIN=target/release/vpr scripts/cross-test.sh
# all`. With `all`, one apt run installs both targets' packages, and the
# x86_64 reference binary (built once, or VPR_NATIVE_BIN) is compared against
# both; docs/arm.md has the measured cost.

set -euo pipefail

[ "$(uname -m)" = x86_64 ] || { echo "cross-test: runs on an x86_64 Debian host (found $(uname -m))" >&2; exit 1; }

SCRIPT_START=$(date +%s)
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"

CROSS_CARGO=/usr/bin/cargo
CROSS_RUSTC=/usr/bin/rustc
TARGET_DIR=${VPR_CROSS_TARGET_DIR:-$ROOT/target/cross}
DETECTORS=(orb brisk akaze sift surf fast agast)
NATIVE_TRIPLE=x86_64-unknown-linux-gnu
# armv7's emulated test set (step 4): the unit and property tests (among them
# the 32-bit audit's: map format counts, PCA and compact shapes, bag and LZ4
# lengths, the PNG header's pixel limit, synthetic sizes), the OpenCV parity
# tests of every detector and primitive (masks and RANSAC included), SIFT's
# and AKAZE's intermediate buffers against OpenCV's CRCs, and the formats
# read and written from input (feature files, bags, maps, compact maps).
THIRTY_TWO_BIT_TESTS=(--lib
    --test opencv_parity --test agast_parity --test brisk_parity --test akaze_parity
    --test surf_parity --test mask_parity --test primitives --test geometry_opencv
    --test sift_stages --test akaze_stages
    --test fixture_format --test bag --test pipeline --test bench_map_cli)

die() {
    echo "cross-test: FAILED: $*" >&2
    exit 1
}
step() { echo; echo "=== cross-test: $*"; }
warn() { echo "cross-test: WARNING: $*" >&2; }
now() { date +%s.%N; }
elapsed() { python3 -c "import sys; print(f'{float(sys.argv[2]) - float(sys.argv[1]):.1f}')" "$1" "$(now)"; }

# ---------------------------------------------------------------- targets

# Per-target facts: Rust triple, dpkg architecture, gcc cross package and
# linker, cross libc package, qemu binary.
target_facts() {
    case "$1" in
    aarch64)
        TRIPLE="aarch64-unknown-linux-gnu"
        DPKG_ARCH="arm64"
        GCC_PKG="gcc-aarch64-linux-gnu"
        LIBC_PKG="libc6-dev-arm64-cross"
        LINKER="aarch64-linux-gnu-gcc"
        STRIP="aarch64-linux-gnu-strip"
        READELF="aarch64-linux-gnu-readelf"
        QEMU="qemu-aarch64"
        TEST_SET=full
        ;;
    armv7)
        TRIPLE="armv7-unknown-linux-gnueabihf"
        DPKG_ARCH="armhf"
        GCC_PKG="gcc-arm-linux-gnueabihf"
        LIBC_PKG="libc6-dev-armhf-cross"
        LINKER="arm-linux-gnueabihf-gcc"
        STRIP="arm-linux-gnueabihf-strip"
        READELF="arm-linux-gnueabihf-readelf"
        QEMU="qemu-arm"
        TEST_SET=32bit
        ;;
    *) die "unknown target '$1' (expected aarch64, armv7 or all)" ;;
    esac
    TRIPLE_ENV=$(echo "$TRIPLE" | tr 'a-z-' 'A-Z_')
    TEST_SET=${VPR_CROSS_TESTS:-$TEST_SET}
    case "$TEST_SET" in
    full) TEST_ARGS=() ;;
    32bit) TEST_ARGS=("${THIRTY_TWO_BIT_TESTS[@]}") ;;
    *) die "VPR_CROSS_TESTS=$TEST_SET: expected full or 32bit" ;;
    esac
}

BUILD_ONLY=0
if [ "${1:-}" = --build-only ]; then
    BUILD_ONLY=1
    shift
fi
case "${1:-aarch64}" in
all) TARGETS=(aarch64 armv7) ;;
aarch64 | armv7) TARGETS=("${1:-aarch64}") ;;
-h | --help)
    sed -n '2,/^$/p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'
    exit 0
    ;;
*) die "unknown target '$1' (expected [--build-only] aarch64, armv7 or all)" ;;
esac
[ $# -le 1 ] || die "one target expected: aarch64, armv7 or all"

# ---------------------------------------------------------------- install

as_root() {
    if [ "$(id -u)" = 0 ]; then
        "$@"
    elif command -v sudo >/dev/null && sudo -n true 2>/dev/null; then
        sudo "$@"
    else
        die "need root to run: $* (run as root, or install the packages listed above)"
    fi
}

pkg_installed() {
    [ "$(dpkg-query -W -f='${db:Status-Status}' "$1" 2>/dev/null)" = installed ]
}

# The Debian mirror apt already uses for the main archive (deb822 or
# one-line format), so backports come from the same place.
debian_mirror() {
    local uri
    uri=$(grep -hs '^URIs:' /etc/apt/sources.list.d/*.sources | awk '{print $2}' |
        grep -v -- '-security' | grep '/debian/\?$' | head -n1 || true)
    if [ -z "$uri" ]; then
        uri=$(grep -hs '^deb ' /etc/apt/sources.list /etc/apt/sources.list.d/*.list |
            awk '{for (i = 2; i <= NF; i++) if ($i ~ /^(http|https|file|mirror)/) {print $i; exit}}' |
            grep -v -- '-security' | head -n1 || true)
    fi
    echo "${uri:-http://deb.debian.org/debian}"
}

install_packages() {
    step "install (apt, idempotent)"
    if ! command -v dpkg >/dev/null || ! command -v apt-get >/dev/null; then
        die "this script installs with apt; it needs a Debian-based machine"
    fi
    local codename
    # shellcheck disable=SC1091
    codename=$(. /etc/os-release && echo "${VERSION_CODENAME:-}")
    local need_update=0 pkgs=() backports=() t
    for t in "${TARGETS[@]}"; do
        target_facts "$t"
        if ! grep -qx "$DPKG_ARCH" <<<"$(dpkg --print-foreign-architectures)"; then
            echo "adding dpkg architecture $DPKG_ARCH"
            as_root dpkg --add-architecture "$DPKG_ARCH"
            need_update=1
        fi
        local p
        for p in rustc-web cargo-web "libstd-rust-web-dev:$DPKG_ARCH" "$GCC_PKG" "$LIBC_PKG"; do
            pkg_installed "$p" || pkgs+=("$p")
        done
    done
    if ! pkg_installed qemu-user; then
        backports=(qemu-user)
        if [ -n "$codename" ] &&
            ! grep -rqs -- "${codename}-backports" /etc/apt/sources.list /etc/apt/sources.list.d/; then
            local mirror
            mirror=$(debian_mirror)
            echo "adding ${codename}-backports from $mirror"
            printf 'Types: deb\nURIs: %s\nSuites: %s-backports\nComponents: main\nSigned-By: /usr/share/keyrings/debian-archive-keyring.gpg\n' \
                "$mirror" "$codename" | as_root tee /etc/apt/sources.list.d/vpr-backports.sources >/dev/null
            need_update=1
        fi
    fi
    # Remove duplicates (rustc-web is listed once per target).
    mapfile -t pkgs < <(printf '%s\n' "${pkgs[@]}" | awk 'NF && !seen[$0]++')
    if [ ${#pkgs[@]} -eq 0 ] && [ ${#backports[@]} -eq 0 ]; then
        echo "all packages present"
        return
    fi
    echo "installing: ${pkgs[*]} ${backports[*]}"
    if [ "$need_update" = 1 ] || [ ${#pkgs[@]} -gt 0 ] || [ ${#backports[@]} -gt 0 ]; then
        as_root apt-get update -q
    fi
    export DEBIAN_FRONTEND=noninteractive
    if [ ${#pkgs[@]} -gt 0 ]; then
        as_root apt-get install -y -q --no-install-recommends "${pkgs[@]}"
    fi
    if [ ${#backports[@]} -gt 0 ]; then
        if [ -n "$codename" ] && grep -q -- "${codename}-backports" <<<"$(apt-cache policy qemu-user)"; then
            as_root apt-get install -y -q --no-install-recommends -t "${codename}-backports" qemu-user
        else
            warn "${codename}-backports has no qemu-user here; installing the release's qemu-user"
            as_root apt-get install -y -q --no-install-recommends qemu-user
        fi
    fi
}

check_tools() {
    if [ ! -x "$CROSS_CARGO" ] || [ ! -x "$CROSS_RUSTC" ]; then
        die "$CROSS_CARGO / $CROSS_RUSTC missing after install"
    fi
    command -v "$LINKER" >/dev/null || die "$LINKER missing after install"
    command -v "$QEMU" >/dev/null || die "$QEMU missing after install"
    [ -d "$("$CROSS_RUSTC" --print sysroot)/lib/rustlib/$TRIPLE/lib" ] ||
        die "no Rust std for $TRIPLE under $("$CROSS_RUSTC" --print sysroot)/lib/rustlib"
}

# ---------------------------------------------------------------- cargo

# Environment for Debian's cargo building for $TRIPLE.
cross_env() {
    export RUSTC=$CROSS_RUSTC
    [ -x /usr/bin/rustdoc ] && export RUSTDOC=/usr/bin/rustdoc
    export "CARGO_TARGET_${TRIPLE_ENV}_LINKER=$LINKER"
    export "CARGO_TARGET_${TRIPLE_ENV}_RUNNER=$QEMU"
    # Only the target's artefacts: with --target, RUSTFLAGS does not reach
    # build scripts and proc macros, which run on the host.
    USER_RUSTFLAGS=${RUSTFLAGS:-}
    export "CARGO_TARGET_${TRIPLE_ENV}_RUSTFLAGS=$USER_RUSTFLAGS -C target-feature=+crt-static"
    unset RUSTFLAGS
}

cross_cargo() {
    "$CROSS_CARGO" "$@" --target "$TRIPLE" --target-dir "$TARGET_DIR"
}

# Crates that exist to compile or find C/C++ code.
C_BUILD_HELPERS='cc|cmake|bindgen|pkg-config|vcpkg|autotools|cxx-build|nasm-rs'

check_no_c() {
    step "$TRIPLE: no crate compiles C/C++ for the target"
    # The test is for C build steps, not for names: a crate compiles C when
    # it uses a C build helper (cc, cmake, ...) or its build script has C,
    # C++ or assembly sources beside it. A `-sys` name alone proves nothing:
    # linux-raw-sys and libbz2-rs-sys (bzip2's default backend) are pure Rust.
    local meta full bad
    full=$("$CROSS_CARGO" tree --target "$TRIPLE" -e normal,build,dev --prefix none --format '{p}' | awk '{print $1}' | sort -u)
    bad=$(grep -E -- "^($C_BUILD_HELPERS)$" <<<"$full" || true)
    [ -z "$bad" ] || die "cargo tree --target $TRIPLE -e normal,build,dev shows C/C++ build helpers: $(echo "$bad" | tr '\n' ' ')"
    meta=$("$CROSS_CARGO" metadata --format-version 1 --filter-platform "$TRIPLE")
    bad=$(python3 -c '
import json, os, sys
names = set(sys.argv[1].split())
c_sources = (".c", ".cc", ".cpp", ".cxx", ".s", ".asm")
for p in json.loads(sys.stdin.read())["packages"]:
    if p["name"] not in names or not any("custom-build" in t["kind"] for t in p["targets"]):
        continue
    root = os.path.dirname(p["manifest_path"])
    found = [os.path.relpath(os.path.join(d, f), root) for d, _, fs in os.walk(root)
             for f in fs if f.lower().endswith(c_sources)]
    if found:
        print(p["name"], p["version"], "(build script, C sources such as " + found[0] + ")")
' "$full" <<<"$meta")
    [ -z "$bad" ] || die "crates with a build script and C/C++/assembly sources in the $TRIPLE test build: $(echo "$bad" | tr '\n' ' ')"
    echo "cargo tree -e normal,build,dev ($(wc -l <<<"$full") crates): no C build helper, no build script with C/C++ sources; -sys crates (pure Rust): $(grep -E -- '-sys$' <<<"$full" | tr '\n' ' ')"
}

size_of() { stat -c %s "$1"; }
human() { python3 -c "import sys; print(f'{int(sys.argv[1]) / 1048576:.2f} MiB')" "$1"; }

# The deployable binary alone (--build-only).
build_release() {
    step "$TRIPLE: release build (static)"
    local t0
    t0=$(now)
    cross_cargo build --release --bin vpr
    BUILD_S=$(elapsed "$t0")
    dist_binary
}

# The test set's binaries and, with them, the `vpr` the integration tests
# run: steps 5-7 compare that one, so the dependencies are compiled once.
build_tests() {
    step "$TRIPLE: release build of the test set ($TEST_SET) and of vpr (static)"
    local t0
    t0=$(now)
    cross_cargo test --release --no-run "${TEST_ARGS[@]}"
    BUILD_S=$(elapsed "$t0")
    dist_binary
}

# Checks that target/cross/T/release/vpr is static and runs, and keeps a copy
# (and a stripped one) in target/cross/dist.
dist_binary() {
    local bin=$TARGET_DIR/$TRIPLE/release/vpr
    [ -x "$bin" ] || die "$bin missing after the build"
    # A program interpreter (ld-linux) means dynamic linking, which hangs
    # under qemu-user and needs a matching glibc on the board.
    if grep -q 'Requesting program interpreter' <<<"$("$READELF" -l "$bin")"; then
        die "$bin is dynamically linked (crt-static did not apply)"
    fi
    echo "$bin: statically linked ($("$READELF" -h "$bin" | awk -F: '/Machine/ {gsub(/^ +/, "", $2); print $2}'))"
    mkdir -p "$TARGET_DIR/dist"
    DIST=$TARGET_DIR/dist/vpr-$TRIPLE
    cp "$bin" "$DIST"
    "$STRIP" -o "$DIST-stripped" "$DIST"
    SIZE=$(size_of "$DIST")
    SIZE_STRIPPED=$(size_of "$DIST-stripped")
    echo "binary: $DIST ($(human "$SIZE")), stripped $DIST-stripped ($(human "$SIZE_STRIPPED")); build ${BUILD_S}s"
    "$QEMU" "$DIST" --version || die "the $TRIPLE binary does not run under $QEMU"
}

run_tests() {
    step "$TRIPLE: cargo test --release ($TEST_SET) under $QEMU (VPR_REDUCED=${VPR_REDUCED:-1})"
    local t0 log=$TARGET_DIR/test-$TRIPLE.log
    t0=$(now)
    local reduced=${VPR_REDUCED:-1} cases=()
    [ "$reduced" = 1 ] && [ -z "${PROPTEST_CASES:-}" ] && cases=(PROPTEST_CASES=64)
    if ! env "${cases[@]}" VPR_REDUCED="$reduced" VPR_TEST_RUNNER="$QEMU" \
        "$CROSS_CARGO" test --release --target "$TRIPLE" --target-dir "$TARGET_DIR" \
        "${TEST_ARGS[@]}" 2>&1 | tee "$log"; then
        die "cargo test --release --target $TRIPLE ($TEST_SET) failed under $QEMU (log: $log)"
    fi
    TEST_S=$(elapsed "$t0")
    # Sum the per-binary "test result:" lines.
    read -r TESTS_PASSED TESTS_FAILED TESTS_IGNORED < <(awk '/^test result:/ {
            for (i = 1; i <= NF; i++) {
                if ($(i + 1) ~ /^passed/) p += $i
                if ($(i + 1) ~ /^failed/) f += $i
                if ($(i + 1) ~ /^ignored/) g += $i
            }
        } END { print p + 0, f + 0, g + 0 }' "$log")
    echo "tests: $TESTS_PASSED passed, $TESTS_FAILED failed, $TESTS_IGNORED ignored; emulated run ${TEST_S}s"
}

# ---------------------------------------------------------------- native

# The x86_64 reference binary, built with the same Debian toolchain and
# flags as the ARM one, so that a difference can only come from the
# architecture (not, say, from a std sort that changed between releases).
build_native() {
    if [ -n "${VPR_NATIVE_BIN:-}" ]; then
        NATIVE=$VPR_NATIVE_BIN
        [ -x "$NATIVE" ] || die "VPR_NATIVE_BIN=$NATIVE is not an executable"
        echo "x86_64 reference binary: $NATIVE (VPR_NATIVE_BIN)"
        return
    fi
    step "x86_64: release build of the reference binary (same toolchain)"
    local t0
    t0=$(now)
    local native_env
    native_env=$(echo "$NATIVE_TRIPLE" | tr 'a-z-' 'A-Z_')
    env "CARGO_TARGET_${native_env}_RUSTFLAGS=$USER_RUSTFLAGS -C target-feature=+crt-static" \
        "$CROSS_CARGO" build --release --bin vpr --target "$NATIVE_TRIPLE" --target-dir "$TARGET_DIR"
    NATIVE=$TARGET_DIR/$NATIVE_TRIPLE/release/vpr
    [ -x "$NATIVE" ] || die "native binary $NATIVE missing"
    NATIVE_BUILD_S=$(elapsed "$t0")
}

# ---------------------------------------------------------------- compare

compare_features() {
    step "$TRIPLE: vpr features, ARM vs x86_64, byte for byte"
    FEATURES_RESULT="not run"
    local out=$TARGET_DIR/compare/$TRIPLE/features arm=$TARGET_DIR/dist/vpr-$TRIPLE
    rm -rf "$out" && mkdir -p "$out"
    local images=("$ROOT"/fixtures/images/*.png)
    [ -e "${images[0]}" ] || die "no fixture images in fixtures/images (git merge main?)"
    # Reduced mode (the default under the script): one photograph per size
    # class and the edge cases, as the reduced parity tests.
    if [ "${VPR_REDUCED:-1}" = 1 ]; then
        images=()
        for name in aero1 graf1 box blank tiny24 noise; do
            images+=("$ROOT/fixtures/images/$name.png")
        done
    fi
    local det img name compared=0 differ=() t0
    t0=$(now)
    for det in "${DETECTORS[@]}"; do
        for img in "${images[@]}"; do
            name=$(basename "$img" .png)
            local base=$out/$det-$name
            if ! "$NATIVE" features "$img" --detector "$det" --json "$base.x86_64.json" 2>"$base.x86_64.err"; then
                die "native vpr features $name --detector $det failed: $(cat "$base.x86_64.err")"
            fi
            if ! "$QEMU" "$arm" features "$img" --detector "$det" --json "$base.$TRIPLE.json" 2>"$base.$TRIPLE.err"; then
                die "ARM ($TRIPLE) vpr features $name --detector $det failed: $(cat "$base.$TRIPLE.err")"
            fi
            compared=$((compared + 1))
            if cmp -s "$base.x86_64.json" "$base.$TRIPLE.json"; then
                echo "identical: $det $name"
            else
                echo "DIFFERENT: $det $name ($(first_difference "$base.x86_64.json" "$base.$TRIPLE.json"))"
                differ+=("$det/$name")
            fi
        done
    done
    FEATURES_S=$(elapsed "$t0")
    if [ ${#differ[@]} -gt 0 ]; then
        FEATURES_RESULT="${#differ[@]} of $compared DIFFER"
        die "$TRIPLE and x86_64 feature JSON differ for (detector/image): ${differ[*]} (files in $out)"
    fi
    FEATURES_RESULT="$compared/$compared identical (detectors: ${DETECTORS[*]})"
    echo "features: $FEATURES_RESULT, ${FEATURES_S}s"
}

# Where two JSON files first differ, for the failure message.
first_difference() {
    python3 - "$1" "$2" <<'EOF'
import json, sys
a, b = (open(p, encoding="utf-8").read() for p in sys.argv[1:3])
i = next((k for k, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))
line = a.count("\n", 0, i) + 1
print(f"first difference at byte {i}, line {line}: x86_64 {a[max(0, i - 40):i + 40]!r} vs ARM {b[max(0, i - 40):i + 40]!r}")
EOF
}

# A small synthetic dataset: a camera flying laterally over a strip of
# fixture photographs. References are 320x240 crops every 160 px; each query
# is shifted by half a step (so it overlaps references i and i+1, its ground
# truth) and slightly darkened. Training images: six committed photographs
# that are not in the strip. Pure python3 (zlib), no image library needed.
make_eval_dataset() {
    python3 - "$ROOT/fixtures" "$1" <<'EOF'
import os, shutil, struct, sys, zlib

fixtures, out = sys.argv[1:3]

def read_gray_png(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    pos, idat, width, height = 8, b"", 0, 0
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            width, height, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", body)
            assert (depth, colour, interlace) == (8, 0, 0), f"{path}: not 8-bit gray"
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    raw, rows, prev = zlib.decompress(idat), [], bytearray(width)
    for y in range(height):
        f, line = raw[y * (width + 1)], bytearray(raw[y * (width + 1) + 1:(y + 1) * (width + 1)])
        for x in range(width):
            a = line[x - 1] if x else 0
            b, c = prev[x], (prev[x - 1] if x else 0)
            if f == 1: line[x] = (line[x] + a) & 255
            elif f == 2: line[x] = (line[x] + b) & 255
            elif f == 3: line[x] = (line[x] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(line)
        prev = line
    return width, height, rows

def write_gray_png(path, rows):
    height, width = len(rows), len(rows[0])
    raw = b"".join(b"\x00" + bytes(r) for r in rows)
    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
    open(path, "wb").write(png)

HEIGHT, W, H, STEP = 480, 320, 240, 160
strip = [bytearray() for _ in range(HEIGHT)]
for name in ("building", "graf1", "leuvenA", "aero1"):
    w, h, rows = read_gray_png(os.path.join(fixtures, "synthetic", "strip", name + ".png"))
    top = (h - HEIGHT) // 2
    for y in range(HEIGHT):
        strip[y] += rows[top + y]
top = (HEIGHT - H) // 2
for d in ("reference", "query", "training"):
    os.makedirs(os.path.join(out, d), exist_ok=True)
xs = list(range(0, len(strip[0]) - W - STEP // 2, STEP))
truth = []
for i, x in enumerate(xs):
    write_gray_png(os.path.join(out, "reference", f"frame_{i:03}.png"),
                   [r[x:x + W] for r in strip[top:top + H]])
    q = x + STEP // 2
    write_gray_png(os.path.join(out, "query", f"frame_{i:03}.png"),
                   [bytes(v * 7 // 8 for v in r[q:q + W]) for r in strip[top + 8:top + 8 + H]])
    refs = [f"frame_{j:03}.png" for j in (i, i + 1) if j < len(xs)]
    truth.append(f"frame_{i:03}.png,{';'.join(refs)}")
open(os.path.join(out, "ground_truth.csv"), "w").write("query,refs\n" + "\n".join(truth) + "\n")
for name in ("stuff", "board", "cards", "home", "fruits", "messi5"):
    shutil.copy(os.path.join(fixtures, "synthetic", "training", name + ".png"), os.path.join(out, "training"))
print(f"synthetic dataset: {len(xs)} references, {len(xs)} queries, 6 training images in {out}")
EOF
}

# The JSON summary without its timing fields, numbers kept as their text.
strip_timing() {
    python3 - "$1" "$2" <<'EOF'
import json, sys

def strip(v):
    if isinstance(v, dict):
        return {k: strip(x) for k, x in v.items() if k != "timing_ms"}
    if isinstance(v, list):
        return [strip(x) for x in v]
    return v

doc = json.loads(open(sys.argv[1], encoding="utf-8").read(), parse_float=str, parse_int=str)
open(sys.argv[2], "w", encoding="utf-8").write(json.dumps(strip(doc), indent=1) + "\n")
EOF
}

compare_eval() {
    step "$TRIPLE: vpr eval --json, ARM vs x86_64 (apart from timing_ms)"
    EVAL_RESULT="not run"
    local out=$TARGET_DIR/compare/$TRIPLE/eval arm=$TARGET_DIR/dist/vpr-$TRIPLE
    rm -rf "$out" && mkdir -p "$out"
    # FAST and AGAST detect keypoints only, without descriptors: they cannot make a map.
    local eval_detectors
    eval_detectors=$(printf '%s\n' "${DETECTORS[@]}" | grep -vxE 'fast|agast' | paste -sd, -)
    make_eval_dataset "$out/data"
    local args=(eval --reference "$out/data/reference" --query "$out/data/query"
        --ground-truth "$out/data/ground_truth.csv" --training "$out/data/training"
        --detector "$eval_detectors" --words 16 --json)
    local t0
    "$NATIVE" "${args[@]}" --out "$out/x86_64" >"$out/x86_64.json" 2>"$out/x86_64.err" ||
        die "native vpr eval failed: $(cat "$out/x86_64.err")"
    t0=$(now)
    "$QEMU" "$arm" "${args[@]}" --out "$out/$TRIPLE" >"$out/$TRIPLE.json" 2>"$out/$TRIPLE.err" ||
        die "ARM ($TRIPLE) vpr eval failed: $(cat "$out/$TRIPLE.err")"
    EVAL_S=$(elapsed "$t0")
    strip_timing "$out/x86_64.json" "$out/x86_64.notiming.json" || die "native eval output is not JSON: $out/x86_64.json"
    strip_timing "$out/$TRIPLE.json" "$out/$TRIPLE.notiming.json" || die "ARM eval output is not JSON: $out/$TRIPLE.json"
    if ! cmp -s "$out/x86_64.notiming.json" "$out/$TRIPLE.notiming.json"; then
        EVAL_RESULT="DIFFERENT"
        diff "$out/x86_64.notiming.json" "$out/$TRIPLE.notiming.json" | head -n 40 >&2 || true
        die "$TRIPLE and x86_64 vpr eval --json differ apart from timing_ms (detectors $eval_detectors; files in $out)"
    fi
    EVAL_RESULT="identical apart from timing_ms (detectors $eval_detectors)"
    echo "eval: $EVAL_RESULT, emulated ${EVAL_S}s"
}

# `vpr localise` on the eval dataset's queries against one map built
# natively (ORB, verification and sequence matching on): the JSON lines,
# apart from timing_ms, must be identical. Under VPR_REDUCED=1 every
# second frame only.
compare_localise() {
    step "$TRIPLE: vpr localise --jsonl, ARM vs x86_64 (apart from timing_ms)"
    LOCALISE_RESULT="not run"
    local out=$TARGET_DIR/compare/$TRIPLE/localise arm=$TARGET_DIR/dist/vpr-$TRIPLE
    local data=$TARGET_DIR/compare/$TRIPLE/eval/data
    rm -rf "$out" && mkdir -p "$out"
    [ -d "$data/query" ] || make_eval_dataset "$data"
    "$NATIVE" map --detector orb --training "$data/training" --images "$data/reference" \
        --words 16 --verify-keypoints 100 --out "$out/map.vprmap" >"$out/map.log" 2>&1 ||
        die "native vpr map failed: $(cat "$out/map.log")"
    local every=1
    [ "${VPR_REDUCED:-1}" = 1 ] && every=2
    local args=(localise "$out/map.vprmap" --images "$data/query" --every "$every"
        --verify 3 --sequence 3)
    local t0 arch
    "$NATIVE" "${args[@]}" --jsonl "$out/x86_64.jsonl" >"$out/x86_64.err" 2>&1 ||
        die "native vpr localise failed: $(cat "$out/x86_64.err")"
    t0=$(now)
    "$QEMU" "$arm" "${args[@]}" --jsonl "$out/$TRIPLE.jsonl" >"$out/$TRIPLE.err" 2>&1 ||
        die "ARM ($TRIPLE) vpr localise failed: $(cat "$out/$TRIPLE.err")"
    LOCALISE_S=$(elapsed "$t0")
    for arch in x86_64 "$TRIPLE"; do
        python3 - "$out/$arch.jsonl" "$out/$arch.notiming.jsonl" <<'EOF' ||
import json, sys
lines = [json.loads(l, parse_float=str, parse_int=str) for l in open(sys.argv[1], encoding="utf-8")]
assert lines, "no JSON line"
for l in lines:
    l.pop("timing_ms", None)
open(sys.argv[2], "w", encoding="utf-8").write("".join(json.dumps(l) + "\n" for l in lines))
EOF
            die "$arch vpr localise output is not JSON lines: $out/$arch.jsonl"
    done
    if ! cmp -s "$out/x86_64.notiming.jsonl" "$out/$TRIPLE.notiming.jsonl"; then
        LOCALISE_RESULT="DIFFERENT"
        diff "$out/x86_64.notiming.jsonl" "$out/$TRIPLE.notiming.jsonl" | head -n 20 >&2 || true
        die "$TRIPLE and x86_64 vpr localise --jsonl differ apart from timing_ms (files in $out)"
    fi
    LOCALISE_RESULT="identical apart from timing_ms ($(wc -l <"$out/x86_64.jsonl") fixes)"
    echo "localise: $LOCALISE_RESULT, emulated ${LOCALISE_S}s"
}

# ---------------------------------------------------------------- main

install_packages
for t in "${TARGETS[@]}"; do
    target_start=$(date +%s)
    target_facts "$t"
    check_tools
    # A subshell per target keeps one target's cargo environment from leaking
    # into the next; a failure inside it ends the script (set -e).
    (
        cross_env
        check_no_c
        if [ "$BUILD_ONLY" = 1 ]; then
            build_release
            exit 0
        fi
        build_tests
        run_tests
        build_native
        compare_features
        compare_eval
        compare_localise
        total=$(($(date +%s) - target_start))
        summary="$TARGET_DIR/summary-$TRIPLE.txt"
        {
            echo "target:            $TRIPLE (static, rustc $("$CROSS_RUSTC" -V | awk '{print $2}'), $($QEMU --version | head -n1))"
            echo "binary:            $(human "$SIZE") ($SIZE bytes), stripped $(human "$SIZE_STRIPPED") ($SIZE_STRIPPED bytes): $DIST"
            echo "build (tests+vpr): ${BUILD_S}s"
            echo "x86_64 ref. build: ${NATIVE_BUILD_S:-not built (VPR_NATIVE_BIN)}${NATIVE_BUILD_S:+s}"
            echo "tests ($TEST_SET):      $TESTS_PASSED passed, $TESTS_FAILED failed, $TESTS_IGNORED ignored (VPR_REDUCED=${VPR_REDUCED:-1})"
            echo "emulated tests:    ${TEST_S}s"
            echo "features vs x86_64: $FEATURES_RESULT${FEATURES_S:+, ${FEATURES_S}s}"
            echo "eval vs x86_64:     $EVAL_RESULT${EVAL_S:+, emulated ${EVAL_S}s}"
            echo "localise vs x86_64: $LOCALISE_RESULT${LOCALISE_S:+, emulated ${LOCALISE_S}s}"
            echo "target total:      ${total}s"
        } | tee "$summary"
    )
done
echo
if [ "$BUILD_ONLY" = 1 ]; then
    echo "cross-test: built (${TARGETS[*]}) in $(($(date +%s) - SCRIPT_START))s: $(echo "$TARGET_DIR"/dist/vpr-*)"
    exit 0
fi
echo "cross-test: OK (${TARGETS[*]}) in $(($(date +%s) - SCRIPT_START))s; summaries in $TARGET_DIR/summary-*.txt"
