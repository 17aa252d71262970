#!/usr/bin/env python3
"""Write the detection masks and OpenCV 4.10's masked references.

Usage:
    pip install -r tools/requirements.txt
    python3 tools/mask_reference.py

For each image of CASES this writes fixtures/masks/<image>.png, a mask of
the image's size drawn by `make_mask` (a pure function of the size), and
for each detector spec fixtures/opencv/masked/<spec-dir>/<image>.vprf.gz:
cv2's detectAndCompute(img, mask) (detect(img, mask) for the keypoint-only
detectors) in the reference format of tools/fixture_io.py (.vprf.gz), on
OpenCV's portable path
(setNumThreads(1), setUseOptimized(False)), as tools/opencv_reference.py
writes the unmasked references. <spec-dir> is spelt as there.

The mask mixes what each detector's mask code can tell apart: zero
rectangles and a zero disc (plain exclusion), a band of value 128 (nonzero,
so kept where a detector reads the mask itself, but cleared by ORB's
threshold at 255 on its upper pyramid levels), and a one-pixel 0/7
checkerboard (below half of every SURF box, and averaged away by ORB's
resize). SURF needs a nonfree build (tools/build_opencv_nonfree.sh); without
cv2.xfeatures2d it is skipped with a message.

Re-running the script reproduces the committed files byte for byte.
"""
import os
import sys

import cv2
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from opencv_reference import create, parse_spec, run, spec_dir, write_features  # noqa: E402

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
# (detector spec, images): every detector on a small and a 640×480 image,
# ORB on an 800×640 one where many corners compete for each level's budget,
# and SIFT with nfeatures (retainBest runs before the mask).
CASES = [(d, ["box", "basketball1"]) for d in ("orb", "brisk", "akaze", "sift", "surf", "fast", "agast")]
CASES += [("orb", ["graf1"]), ("sift:nfeatures=200", ["box"])]


def make_mask(width, height):
    """The test mask of a width × height image (uint8, row-major)."""
    m = np.full((height, width), 255, np.uint8)
    m[height // 4:height // 2, width // 8:3 * width // 8] = 0
    yy, xx = np.mgrid[0:height, 0:width]
    r = min(width, height) // 6
    m[(xx - 7 * width // 10) ** 2 + (yy - 7 * height // 20) ** 2 <= r * r] = 0
    m[3 * height // 5:3 * height // 4, :] = 128
    board = (xx + yy) % 2 == 0
    region = (yy >= 3 * height // 4) & (yy < 19 * height // 20) & (xx >= width // 2) & (xx < 4 * width // 5)
    m[region & board] = 0
    m[region & ~board] = 7
    m[:, : width // 16] = 0
    return m


def main():
    cv2.setNumThreads(1)
    cv2.setUseOptimized(False)
    images = sorted({i for _, names in CASES for i in names})
    masks = {}
    for stem in images:
        img = cv2.imread(os.path.join(ROOT, "fixtures", "images", stem + ".png"), cv2.IMREAD_GRAYSCALE)
        mask = make_mask(img.shape[1], img.shape[0])
        os.makedirs(os.path.join(ROOT, "fixtures", "masks"), exist_ok=True)
        ok, png = cv2.imencode(".png", mask, [cv2.IMWRITE_PNG_COMPRESSION, 9])
        assert ok
        with open(os.path.join(ROOT, "fixtures", "masks", stem + ".png"), "wb") as f:
            f.write(png.tobytes())
        masks[stem] = (img, mask)
    for spec, names in CASES:
        name, kwargs = parse_spec(spec)
        det = create(name, **kwargs)
        if det is None:
            print(f"{spec}: skipped, this OpenCV build has no cv2.xfeatures2d (nonfree SURF)", file=sys.stderr)
            continue
        for stem in names:
            img, mask = masks[stem]
            if name in ("fast", "agast"):
                kps, desc = det.detect(img, mask), None
            else:
                kps, desc = det.detectAndCompute(img, mask)
            unmasked = len(run(name, det, img)[0])
            write_features(os.path.join(ROOT, "fixtures", "opencv", "masked", spec_dir(spec), stem),
                           name, img, kps, desc, as_json=False)
            print(f"{spec:20} {stem:12} {len(kps):6} keypoints masked, {unmasked:6} unmasked")


if __name__ == "__main__":
    main()
