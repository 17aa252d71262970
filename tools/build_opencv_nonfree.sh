#!/usr/bin/env bash
# Builds OpenCV 4.10 with opencv_contrib and the nonfree modules (SURF) from
# the opencv-contrib-python-headless 4.10.0.84 source distribution, for
# regenerating the SURF reference fixtures (`tools/opencv_reference.py`).
#
# Usage: tools/build_opencv_nonfree.sh [PREFIX]   (default PREFIX: /opt/opencv-nonfree)
#
# The pip wheels ship no SURF: it is patented ("nonfree") and only compiled
# with -DOPENCV_ENABLE_NONFREE=ON. CI never runs this; the fixtures it makes
# are committed. About 25 minutes on 2 cores. IPP is off so that the build
# has no prebuilt binary blobs; SURF does not use IPP anyway.
set -euo pipefail

PREFIX="${1:-/opt/opencv-nonfree}"
VERSION=4.10.0.84
SRC="$PREFIX/src"
BUILD="$PREFIX/build"
INST="$PREFIX/install"
PY="$PREFIX/python"
mkdir -p "$SRC" "$BUILD" "$INST" "$PY"

if ! command -v cmake >/dev/null || ! command -v ninja >/dev/null || [ ! -e /usr/include/python3.11/Python.h ] \
    || ! /usr/bin/python3 -c 'import numpy' 2>/dev/null; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq cmake ninja-build libpython3.11-dev python3-numpy
fi

SDIST_DIR="$SRC/opencv-contrib-python-headless-$VERSION"
if [ ! -d "$SDIST_DIR/opencv_contrib" ]; then
    # pip prepares the sdist's metadata while downloading it; in an isolated
    # build environment that pulls a scikit-build without `cmaker.CMaker`
    # (removed in 0.18), which the 4.10 setup.py needs, so pin it here.
    pip install -q "scikit-build==0.17.6" "setuptools<70" cmake
    pip download --no-deps --no-build-isolation --no-binary opencv-contrib-python-headless \
        "opencv-contrib-python-headless==$VERSION" -d "$SRC"
    tar -xzf "$SRC/opencv-contrib-python-headless-$VERSION.tar.gz" -C "$SRC"
fi

cmake -G Ninja -S "$SDIST_DIR/opencv" -B "$BUILD" \
    -DCMAKE_BUILD_TYPE=Release \
    -DOPENCV_EXTRA_MODULES_PATH="$SDIST_DIR/opencv_contrib/modules" \
    -DBUILD_LIST=core,imgproc,imgcodecs,features2d,flann,xfeatures2d,python3,python_bindings_generator \
    -DOPENCV_ENABLE_NONFREE=ON -DWITH_IPP=OFF -DBUILD_TESTS=OFF -DBUILD_PERF_TESTS=OFF \
    -DPYTHON3_EXECUTABLE=/usr/bin/python3 -DOPENCV_PYTHON3_INSTALL_PATH="$PY" \
    -DCMAKE_INSTALL_PREFIX="$INST"
ninja -C "$BUILD"
ninja -C "$BUILD" install

cat <<EOF
OpenCV 4.10 with nonfree SURF is installed under $INST.
Use it with:
  PYTHONPATH=$PY LD_LIBRARY_PATH=$INST/lib /usr/bin/python3 -c 'import cv2; print(cv2.xfeatures2d.SURF_create())'
Regenerate the SURF fixtures with:
  PYTHONPATH=$PY LD_LIBRARY_PATH=$INST/lib /usr/bin/python3 tools/opencv_reference.py --detector surf
EOF
