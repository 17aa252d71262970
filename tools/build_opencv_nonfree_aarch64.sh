#!/usr/bin/env bash
# Cross-compiles OpenCV 4.10 with opencv_contrib's nonfree xfeatures2d (SURF)
# for aarch64, and links tools/opencv_arm/opencv_count.cpp against it: a
# static aarch64 binary that tools/arm_insn_count.py counts under QEMU as
# SURF's OpenCV side (the opencv-python-headless aarch64 wheel has no SURF).
#
# Usage: tools/build_opencv_nonfree_aarch64.sh [PREFIX]
#        (default PREFIX: ~/.cache/vpr-qemu/opencv-nonfree-aarch64)
#
# Sources: the opencv-contrib-python-headless 4.10.0.84 sdist, as
# tools/build_opencv_nonfree.sh (reused from /opt/opencv-nonfree/src when that
# build has unpacked it, else downloaded with pip into PREFIX/src). Compiler:
# Debian's aarch64-linux-gnu-g++ with OpenCV's own aarch64 toolchain file.
# Release, static libraries, only the modules SURF, SIFT and ORB need plus
# imgcodecs with the bundled libpng and zlib; OpenCV's default aarch64 CPU
# baseline and dispatch (NEON, as the pip wheel); carotene (OpenCV's ARM HAL)
# left at its default, on, as in the wheel; no Python, no OpenCL (a static
# binary cannot load it; with no device the wheel runs the same CPU code), no
# IPP. The pthreads parallel backend stays as in the wheel and the driver calls
# cv::setNumThreads(1); ITT off (the wheel has it; it only serves profilers). CI
# never runs this. 56 minutes on 2 cores shared at load 10-17 (2026-12-22).
set -euo pipefail

ROOT="$(cd "$(dirname "$0")/.." && pwd)"
PREFIX="${1:-$HOME/.cache/vpr-qemu/opencv-nonfree-aarch64}"
VERSION=4.10.0.84
BUILD="$PREFIX/build"
INST="$PREFIX/install"
BIN="$PREFIX/bin"
mkdir -p "$BUILD" "$INST" "$BIN"

if ! command -v aarch64-linux-gnu-g++ >/dev/null || ! command -v cmake >/dev/null \
    || ! command -v ninja >/dev/null; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq g++-aarch64-linux-gnu cmake ninja-build
fi

SDIST_DIR="/opt/opencv-nonfree/src/opencv-contrib-python-headless-$VERSION"
if [ ! -d "$SDIST_DIR/opencv_contrib" ]; then
    SRC="$PREFIX/src"
    SDIST_DIR="$SRC/opencv-contrib-python-headless-$VERSION"
    mkdir -p "$SRC"
    if [ ! -d "$SDIST_DIR/opencv_contrib" ]; then
        # As tools/build_opencv_nonfree.sh: the 4.10 setup.py needs a
        # scikit-build with `cmaker.CMaker` (removed in 0.18).
        pip install -q "scikit-build==0.17.6" "setuptools<70" cmake
        pip download --no-deps --no-build-isolation --no-binary opencv-contrib-python-headless \
            "opencv-contrib-python-headless==$VERSION" -d "$SRC"
        tar -xzf "$SRC/opencv-contrib-python-headless-$VERSION.tar.gz" -C "$SRC"
    fi
fi

if [ ! -e "$INST/lib/libopencv_xfeatures2d.a" ]; then
    # CMAKE_POLICY_VERSION_MINIMUM: CMake 4 refuses the bundled 3rdparty
    # projects' old cmake_minimum_required without it.
    cmake -G Ninja -S "$SDIST_DIR/opencv" -B "$BUILD" \
        -DCMAKE_TOOLCHAIN_FILE="$SDIST_DIR/opencv/platforms/linux/aarch64-gnu.toolchain.cmake" \
        -DCMAKE_POLICY_VERSION_MINIMUM=3.5 \
        -DCMAKE_BUILD_TYPE=Release -DBUILD_SHARED_LIBS=OFF -DCMAKE_INSTALL_PREFIX="$INST" \
        -DOPENCV_EXTRA_MODULES_PATH="$SDIST_DIR/opencv_contrib/modules" \
        -DBUILD_LIST=core,imgproc,imgcodecs,features2d,flann,calib3d,xfeatures2d \
        -DOPENCV_ENABLE_NONFREE=ON -DWITH_IPP=OFF -DWITH_OPENCL=OFF \
        -DBUILD_TESTS=OFF -DBUILD_PERF_TESTS=OFF -DBUILD_EXAMPLES=OFF -DBUILD_DOCS=OFF \
        -DBUILD_opencv_apps=OFF -DBUILD_JAVA=OFF -DBUILD_opencv_python3=OFF -DBUILD_opencv_python2=OFF \
        -DWITH_PNG=ON -DBUILD_PNG=ON -DBUILD_ZLIB=ON -DWITH_JPEG=OFF -DWITH_TIFF=OFF -DWITH_WEBP=OFF \
        -DWITH_OPENJPEG=OFF -DWITH_JASPER=OFF -DWITH_OPENEXR=OFF -DWITH_AVIF=OFF -DWITH_IMGCODEC_HDR=OFF \
        -DWITH_IMGCODEC_SUNRASTER=OFF -DWITH_IMGCODEC_PXM=OFF -DWITH_IMGCODEC_PFM=OFF \
        -DWITH_GTK=OFF -DWITH_QT=OFF -DWITH_FFMPEG=OFF -DWITH_GSTREAMER=OFF -DWITH_V4L=OFF \
        -DWITH_1394=OFF -DWITH_VTK=OFF -DWITH_EIGEN=OFF -DWITH_LAPACK=OFF -DWITH_PROTOBUF=OFF \
        -DWITH_ADE=OFF -DWITH_OPENMP=OFF -DWITH_TBB=OFF -DWITH_ITT=OFF -DWITH_VA=OFF -DWITH_VA_INTEL=OFF \
        -DWITH_CUDA=OFF -DWITH_OPENVX=OFF -DWITH_QUIRC=OFF -DWITH_FLATBUFFERS=OFF
    nice ninja -C "$BUILD" -j2
    ninja -C "$BUILD" install >/dev/null
fi

# Static, as vpr's +crt-static binary: QEMU then needs no sysroot.
LIBS=("$INST"/lib/libopencv_*.a "$INST"/lib/opencv4/3rdparty/*.a)
nice aarch64-linux-gnu-g++ -std=c++17 -O2 -static -o "$BIN/opencv_count" \
    "$ROOT/tools/opencv_arm/opencv_count.cpp" -I"$INST/include/opencv4" \
    -Wl,--start-group "${LIBS[@]}" -Wl,--end-group -lpthread -ldl
echo "$BIN/opencv_count"
