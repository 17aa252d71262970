#!/usr/bin/env bash
# Build a QEMU user-mode emulator for aarch64 with TCG plugin support, and its
# instruction-counting plugins (libinsn, libhowvec), from Debian's public
# source package. Debian's qemu-user is built without --enable-plugins, so it
# cannot count guest instructions; tools/arm_insn_count.py needs this build.
#
# Usage: tools/build_qemu_plugins.sh            (prints the install prefix)
#
# Source: `apt-get source qemu` of Debian bookworm (QEMU 7.2, the upstream
# release tarball repacked by Debian without non-free blobs), fetched through
# a deb-src entry added beside the mirror apt already uses. Built for the
# aarch64-linux-user target only (a few minutes on 2 cores), with the plugins
# of tests/plugin (libinsn) and contrib/plugins (libhowvec; its aarch64
# class table gets one extra row, "AdvSIMD vector", see below).
#
# Cached outside the repository in ${VPR_QEMU_CACHE:-~/.cache/vpr-qemu}:
#   src/      the source package (.dsc, .orig.tar.xz, .debian.tar.xz)
#   build/    the configured tree
#   bin/qemu-aarch64, plugins/libinsn.so, plugins/libhowvec.so,
#   plugins/libhotblocks.so
# A second run with everything present does nothing. Needs root (or
# password-less sudo) for the apt steps only.
set -euo pipefail

CACHE=${VPR_QEMU_CACHE:-$HOME/.cache/vpr-qemu}
VERSION=1:7.2+dfsg-7+deb12u18
UPSTREAM=7.2
BUILD_DEPS=(meson ninja-build libglib2.0-dev pkg-config python3 flex bison dpkg-dev)

if [ -x "$CACHE/bin/qemu-aarch64" ] && [ -f "$CACHE/plugins/libinsn.so" ] &&
    [ -f "$CACHE/plugins/libhowvec.so" ] && [ -f "$CACHE/plugins/libhotblocks.so" ]; then
    echo "$CACHE"
    exit 0
fi

as_root() {
    if [ "$(id -u)" = 0 ]; then
        "$@"
    elif command -v sudo >/dev/null && sudo -n true 2>/dev/null; then
        sudo "$@"
    else
        echo "build_qemu_plugins: need root to run: $*" >&2
        exit 1
    fi
}

missing=()
for p in "${BUILD_DEPS[@]}"; do
    [ "$(dpkg-query -W -f='${db:Status-Status}' "$p" 2>/dev/null)" = installed ] || missing+=("$p")
done
SRC_LIST=/etc/apt/sources.list.d/vpr-qemu-src.sources
if ! grep -qx "Version: $VERSION" <<<"$(apt-cache showsrc qemu 2>/dev/null)"; then
    printf 'Types: deb-src\nURIs: http://deb.debian.org/debian\nSuites: bookworm\nComponents: main\nSigned-By: /usr/share/keyrings/debian-archive-keyring.gpg\n' |
        as_root tee "$SRC_LIST" >/dev/null
    as_root apt-get update -q
fi
if [ ${#missing[@]} -gt 0 ]; then
    DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

mkdir -p "$CACHE/src"
cd "$CACHE/src"
[ -f "qemu_${VERSION#1:}.dsc" ] || apt-get source --download-only "qemu=$VERSION"
TREE=$CACHE/src/qemu-$UPSTREAM
if [ ! -f "$TREE/configure" ]; then
    # The upstream tree only (Debian repacks it without the firmware blobs,
    # hence --disable-install-blobs): Debian's patches concern its packaging and
    # system integration, not the TCG or the plugin API.
    rm -rf "$TREE" && mkdir -p "$TREE"
    tar -xJf "qemu_${UPSTREAM}+dfsg.orig.tar.xz" -C "$TREE" --strip-components=1
    # howvec's aarch64 table has one class, "Scalar FP", for the whole SIMD
    # & FP data-processing space (op0 = x111). Split off the Advanced SIMD
    # vector instructions (bit 28 clear: 0Q?01110…) so the vector share can
    # be read from the report; the first matching row of the table wins.
    sed -i 's|^    { "Scalar FP ",          "fpsimd", 0x0e000000, 0x0e000000, COUNT_CLASS},|    { "AdvSIMD vector",      "advsimd", 0x1e000000, 0x0e000000, COUNT_CLASS},\n&|' \
        "$TREE/contrib/plugins/howvec.c"
    grep -q '"AdvSIMD vector"' "$TREE/contrib/plugins/howvec.c" ||
        { echo "build_qemu_plugins: howvec.c patch did not apply" >&2; exit 1; }
fi

# hotblocks prints its 20 most executed blocks; the profile needs them all.
sed -i 's|^static guint64 limit = 20;|static guint64 limit = 1 << 30;|' "$TREE/contrib/plugins/hotblocks.c"
grep -q 'limit = 1 << 30;' "$TREE/contrib/plugins/hotblocks.c" ||
    { echo "build_qemu_plugins: hotblocks.c patch did not apply" >&2; exit 1; }

mkdir -p "$CACHE/build"
cd "$CACHE/build"
if [ ! -f build.ninja ]; then
    "$TREE/configure" --target-list=aarch64-linux-user --enable-plugins \
        --disable-docs --disable-werror --disable-capstone --disable-slirp \
        --disable-tools --disable-guest-agent --disable-install-blobs --meson=meson
fi
ninja -j "${VPR_QEMU_JOBS:-2}" qemu-aarch64
# The plugins are shared objects built against the tree's qemu-plugin.h:
# tests/plugin by meson, contrib/plugins by its own Makefile.
ninja -j "${VPR_QEMU_JOBS:-2}" tests/plugin/libinsn.so
make -C "$CACHE/build/contrib/plugins" libhowvec.so libhotblocks.so

mkdir -p "$CACHE/bin" "$CACHE/plugins"
cp qemu-aarch64 "$CACHE/bin/"
cp tests/plugin/libinsn.so contrib/plugins/libhowvec.so contrib/plugins/libhotblocks.so "$CACHE/plugins/"
"$CACHE/bin/qemu-aarch64" --version | head -n1 >&2
echo "$CACHE"
