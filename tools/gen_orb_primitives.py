#!/usr/bin/env python3
"""Write the small OpenCV 4.10 references of tests/orb_stages.rs.

Usage: python3 tools/gen_orb_primitives.py

Into fixtures/opencv/primitives/:
- resize_src.png: the top-left 64x48 pixels of fixtures/images/box.png;
- resize_<w>x<h>.png: cv2.resize(src, (w, h), interpolation=cv2.INTER_LINEAR_EXACT)
  for down-, up- and mixed scalings, and the exact halving (32x24) where
  OpenCV switches to INTER_AREA;
- gaussian_kernels.json: cv2.getGaussianKernel(n, sigma, cv2.CV_64F) as exact
  float64 bit patterns (hex), for the kernels the detectors use;
- orb_<variant>_box.vprf.gz: cv2.ORB_create(<non-default parameters>)
  .detectAndCompute on box.png, in the reference feature format of
  tools/fixture_io.py (as tools/opencv_reference.py), one file per
  parameter variant.

OpenCV runs single-threaded on its portable path (cv2.setNumThreads(1),
cv2.setUseOptimized(False)), as for the other references. The gzip streams
carry no time stamp, so re-running reproduces the files byte for byte.
"""
import json
import os
import struct
import sys

import cv2
import numpy as np

import fixture_io

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
OUT = os.path.join(ROOT, "fixtures", "opencv", "primitives")
RESIZE_SIZES = [(53, 40), (37, 28), (80, 60), (7, 5), (1, 1), (64, 20), (33, 48), (32, 24)]
KERNELS = [(7, 2.0), (9, 1.6), (13, 2.5), (20, 3.3), (5, 1.0), (11, 1.2263)]
ORB_VARIANTS = {
    "wta3": dict(nfeatures=100, WTA_K=3),
    "wta4": dict(nfeatures=100, WTA_K=4),
    "fastscore": dict(nfeatures=100, scoreType=cv2.ORB_FAST_SCORE),
    "patch21": dict(nfeatures=100, patchSize=21, edgeThreshold=15),
    "firstlevel2": dict(nfeatures=100, firstLevel=2),
    "levels3sf15": dict(nfeatures=100, nlevels=3, scaleFactor=1.5, fastThreshold=12),
}


def main():
    cv2.setNumThreads(1)
    cv2.setUseOptimized(False)
    os.makedirs(OUT, exist_ok=True)
    box = cv2.imread(os.path.join(ROOT, "fixtures", "images", "box.png"), cv2.IMREAD_GRAYSCALE)
    if box is None:
        sys.exit("missing fixtures/images/box.png")
    src = box[:48, :64].copy()
    cv2.imwrite(os.path.join(OUT, "resize_src.png"), src)
    for w, h in RESIZE_SIZES:
        out = cv2.resize(src, (w, h), interpolation=cv2.INTER_LINEAR_EXACT)
        cv2.imwrite(os.path.join(OUT, f"resize_{w}x{h}.png"), out)
    kernels = []
    for n, sigma in KERNELS:
        k = cv2.getGaussianKernel(n, sigma, cv2.CV_64F).ravel()
        kernels.append({"n": n, "sigma": sigma,
                        "f64_bits": [struct.pack(">d", float(v)).hex() for v in k]})
    with open(os.path.join(OUT, "gaussian_kernels.json"), "w") as f:
        json.dump(kernels, f, indent=1)
        f.write("\n")
    for name, params in ORB_VARIANTS.items():
        kps, desc = cv2.ORB_create(**params).detectAndCompute(box, None)
        desc = np.zeros((0, 32), np.uint8) if desc is None else desc
        fixture_io.write(os.path.join(OUT, f"orb_{name}_box{fixture_io.EXTENSION}"), "orb",
                         int(box.shape[1]), int(box.shape[0]), fixture_io.from_opencv(kps), desc)


if __name__ == "__main__":
    main()
