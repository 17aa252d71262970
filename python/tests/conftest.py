"""Shared helpers of the vpr Python tests: paths, the one fixture loader,
and bit-exact comparison against OpenCV's references."""
import gzip
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import vpr

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
FIXTURES = os.path.join(ROOT, "fixtures")
sys.path.insert(0, os.path.join(ROOT, "tools"))
import fixture_io  # noqa: E402  (the repository's reader of the reference format)
KEYPOINT_FIELDS = ("x", "y", "size", "angle", "response", "octave", "class_id")


def load_fixture(path):
    """A reference of fixtures/opencv/: ``(keypoints, descriptors)``.

    ``keypoints`` is a structured array of float32 x, y, size, angle,
    response and int32 octave, class_id; ``descriptors`` a uint8 / float32
    (N, D) array, or None where the reference has none (keypoint-only
    detectors) or no rows. The format (``.vprf.gz``) is read by the
    repository's own reader, tools/fixture_io.py."""
    _, _, _, columns, desc = fixture_io.read(path)
    n = len(columns["x"])
    kps = np.zeros(n, dtype=[(f, np.float32) for f in KEYPOINT_FIELDS[:5]] + [("octave", np.int32), ("class_id", np.int32)])
    for f in KEYPOINT_FIELDS:
        kps[f] = columns[f]
    if desc is None or desc.shape[0] == 0:
        return kps, None
    return kps, np.array(desc)


def fixture_path(folder, image):
    return os.path.join(FIXTURES, "opencv", folder, image + fixture_io.EXTENSION)


def image(name):
    return vpr.imread(os.path.join(FIXTURES, "images", name + ".png"))


def mask(name):
    return vpr.imread(os.path.join(FIXTURES, "masks", name + ".png"))


def keypoint_array(keypoints):
    """vpr (or cv2) keypoints as the loader's structured array."""
    return np.array([(k.pt[0], k.pt[1], k.size, k.angle, k.response, k.octave, k.class_id) for k in keypoints],
                    dtype=[(f, np.float32) for f in KEYPOINT_FIELDS[:5]] + [("octave", np.int32), ("class_id", np.int32)])


def assert_bit_exact(keypoints, descriptors, reference, what):
    """Same count, every field bit-equal in OpenCV's order, every descriptor value bit-equal."""
    ref_k, ref_d = reference
    ours = keypoint_array(keypoints)
    assert len(ours) == len(ref_k), f"{what}: {len(ours)} keypoints, OpenCV has {len(ref_k)}"
    for f in KEYPOINT_FIELDS:
        a, b = ours[f], ref_k[f]
        if a.dtype == np.float32:
            a, b = a.view(np.uint32), b.view(np.uint32)
        bad = np.nonzero(a != b)[0]
        assert bad.size == 0, f"{what}: keypoint {bad[0]} differs in {f}: {ours[bad[0]]} vs {ref_k[bad[0]]}"
    if ref_d is None:
        assert descriptors is None, f"{what}: descriptors where OpenCV has none"
        return
    assert descriptors is not None, f"{what}: no descriptors, OpenCV has {ref_d.shape}"
    assert descriptors.dtype == ref_d.dtype and descriptors.shape == ref_d.shape, \
        f"{what}: descriptors {descriptors.dtype}{descriptors.shape}, OpenCV {ref_d.dtype}{ref_d.shape}"
    view = np.uint32 if ref_d.dtype == np.float32 else np.uint8
    bad = np.nonzero((descriptors.view(view) != ref_d.view(view)).any(axis=1))[0]
    assert bad.size == 0, f"{what}: descriptor {bad[0]} differs"


@pytest.fixture(scope="session")
def vpr_cli():
    """The vpr binary for the CLI round trips: $VPR_BIN, else target/release/vpr."""
    path = os.environ.get("VPR_BIN") or os.path.join(ROOT, "target", "release", "vpr")
    if not os.path.exists(path):
        path = shutil.which("vpr")
    assert path and os.path.exists(path), "build the CLI first (cargo build --release) or set VPR_BIN"
    return lambda *args: subprocess.run([path, *map(str, args)], check=True, capture_output=True, text=True).stdout
