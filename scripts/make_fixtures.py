#!/usr/bin/env python3
"""Generate the fixture images of vpr from OpenCV's sample photographs.

Usage:
    apt-get download opencv-doc && dpkg -x opencv-doc_*.deb /tmp/ocvdoc
    pip install -r tools/requirements.txt
    python3 scripts/make_fixtures.py /tmp/ocvdoc/usr/share/doc/opencv-doc/examples/data

Writes (all 8-bit grayscale PNG, so that no JPEG decoder difference enters
the parity tests):
  fixtures/images/           the parity images: ten photographs as
                             cv2.imread(path, IMREAD_GRAYSCALE) decodes them,
                             plus generated edge cases (blank, tiny24, noise)
  fixtures/synthetic/strip/  the photographs assembled into the scene strip of
                             the embedded synthetic aerial dataset
  fixtures/synthetic/training/
                             unrelated photographs the dictionary is trained on
                             (none of them shows a strip scene), at most 640 px wide

The output is deterministic: the noise image comes from a seeded generator and
PNGs are written by OpenCV's encoder with fixed settings.

The OpenCV references of these images (fixtures/opencv/) are written by
tools/opencv_reference.py, in the format of tools/fixture_io.py. A
2048x1536 upscale of aero1 (`large`) is no longer a fixture: it exercised
no code the other sizes miss (tests/common/mod.rs, FIXTURE_IMAGES), and
tools/bench_bag.py makes the same upscale itself.
"""
import os
import sys

import cv2
import numpy as np

PARITY = ["aero1.jpg", "aero3.jpg", "graf1.png", "graf3.png", "box.png",
          "box_in_scene.png", "building.jpg", "basketball1.png", "baboon.jpg",
          "leuvenA.jpg"]
STRIP = ["building.jpg", "graf1.png", "leuvenA.jpg", "aero1.jpg", "box_in_scene.png"]
# Other views of strip scenes (aero3, graf3, leuvenB, box) must stay out of training.
TRAINING = ["baboon.jpg", "basketball1.png", "fruits.jpg", "home.jpg", "messi5.jpg",
            "starry_night.jpg", "stuff.jpg", "board.jpg", "butterfly.jpg", "apple.jpg",
            "orange.jpg", "smarties.png", "squirrel_cls.jpg", "rubberwhale1.png",
            "aloeL.jpg", "chicky_512.png", "ela_original.jpg", "licenseplate_motion.jpg",
            "sudoku.png", "cards.png"]
NOISE_SEED = 20240613
PNG = [cv2.IMWRITE_PNG_COMPRESSION, 9]


def gray(src, name):
    img = cv2.imread(os.path.join(src, name), cv2.IMREAD_GRAYSCALE)
    if img is None:
        sys.exit(f"cannot read {name} in {src}")
    return img


def write(path, img):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    if not cv2.imwrite(path, img, PNG):
        sys.exit(f"cannot write {path}")


def stem(name):
    return os.path.splitext(name)[0]


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    src = sys.argv[1]
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "fixtures")

    for name in PARITY:
        write(os.path.join(root, "images", stem(name) + ".png"), gray(src, name))
    write(os.path.join(root, "images", "blank.png"), np.full((480, 640), 128, np.uint8))
    # Smaller than ORB's 31-pixel edge threshold on every side: no keypoint can exist.
    tiny = gray(src, "aero1.jpg")[228:252, 308:332].copy()
    write(os.path.join(root, "images", "tiny24.png"), tiny)
    rng = np.random.default_rng(NOISE_SEED)
    write(os.path.join(root, "images", "noise.png"),
          rng.integers(0, 256, size=(240, 320), dtype=np.uint8))

    for name in STRIP:
        write(os.path.join(root, "synthetic", "strip", stem(name) + ".png"), gray(src, name))
    for name in TRAINING:
        img = gray(src, name)
        h, w = img.shape
        if w > 640:
            img = cv2.resize(img, (640, round(h * 640 / w)), interpolation=cv2.INTER_AREA)
        write(os.path.join(root, "synthetic", "training", stem(name) + ".png"), img)


if __name__ == "__main__":
    main()
