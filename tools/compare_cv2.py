#!/usr/bin/env python3
"""Compare the `vpr` Python package with a live cv2 on any folder of images.

Usage:
    pip install opencv-python-headless==4.10.0.84 ./python
    python3 tools/compare_cv2.py FOLDER [--detectors orb,sift,...] [--mask] [--compute]
                                 [--optimized] [--max-side N]

For every image (PNG, JPEG, read by cv2 as IMREAD_GRAYSCALE and given to
both) and every detector, cv2.<Detector>_create() and vpr.<Detector>_create()
run detectAndCompute (detect for FAST and AGAST) with default parameters,
and the outputs are compared bit for bit:
- `exact`: images whose keypoints (count, order, every field) and
  descriptors are all identical;
- `kp set`: share of cv2's keypoints that vpr also returns (same x, y, size,
  angle, response, octave, class_id bits, at any position);
- `desc`: share of those keypoints whose descriptor row is identical.

--mask also runs both with a detection mask (tools/mask_reference.py's),
--compute runs vpr's compute() on cv2's own keypoints (cv2.KeyPoint objects
passed straight in) against cv2's compute(), and --optimized leaves cv2 on
its default optimised path instead of the portable one vpr reproduces
(cv2.setUseOptimized(False); SIFT's AVX2 path differs in the last bits).
cv2 runs single-threaded (cv2.setNumThreads(1)), as for the committed
references: measured here, multi-threaded cv2 4.10 returns other AKAZE and
SIFT keypoints (86% and 98.6% of the set on fixtures/images), so the
comparison is against its one-thread output; --cv2-threads N changes that.
SURF is compared when cv2 has xfeatures2d (a nonfree build). The exit status
is 1 if any image is not exact.
"""
import argparse
import os
import sys

import cv2
import numpy as np

import vpr

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from mask_reference import make_mask  # noqa: E402

DETECTORS = ["orb", "brisk", "akaze", "sift", "surf", "fast", "agast"]
FACTORY = {"orb": "ORB_create", "brisk": "BRISK_create", "akaze": "AKAZE_create", "sift": "SIFT_create",
           "fast": "FastFeatureDetector_create", "agast": "AgastFeatureDetector_create"}
KEYPOINTS_ONLY = {"fast", "agast"}


def create(module, name):
    if name == "surf":
        return module.xfeatures2d.SURF_create()
    return getattr(module, FACTORY[name])()


def fields(kps):
    """Each keypoint's fields as exact bits."""
    return [tuple(np.float32(v).view(np.uint32).item() for v in (k.pt[0], k.pt[1], k.size, k.angle, k.response))
            + (k.octave, k.class_id) for k in kps]


def rows(desc):
    if desc is None:
        return []
    view = np.uint32 if desc.dtype == np.float32 else np.uint8
    return [r.tobytes() for r in desc.view(view)]


def compare(cv_out, vpr_out):
    """(exact, cv2 keypoints, shared keypoints, shared with identical descriptor)."""
    (ck, cd), (vk, vd) = cv_out, vpr_out
    cf, vf = fields(ck), fields(vk)
    cr, vr = rows(cd), rows(vd)
    exact = cf == vf and cr == vr and (cd is None) == (vd is None)
    where = {}
    for i, f in enumerate(vf):
        where.setdefault(f, []).append(i)
    shared = same_desc = 0
    for i, f in enumerate(cf):
        if where.get(f):
            j = where[f].pop(0)
            shared += 1
            same_desc += bool(cr) and bool(vr) and cr[i] == vr[j]
    return exact, len(cf), shared, same_desc


def run(det, name, img, mask):
    if name in KEYPOINTS_ONLY:
        return det.detect(img, mask), None
    return det.detectAndCompute(img, mask)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("folder")
    p.add_argument("--detectors", default=",".join(DETECTORS))
    p.add_argument("--mask", action="store_true", help="also compare with a detection mask")
    p.add_argument("--compute", action="store_true", help="also compare compute() on cv2's keypoints")
    p.add_argument("--optimized", action="store_true", help="cv2 on its default optimised path")
    p.add_argument("--max-side", type=int, default=0, help="skip images with a longer side")
    p.add_argument("--cv2-threads", type=int, default=1,
                   help="cv2.setNumThreads (default 1, as the committed references)")
    args = p.parse_args()
    cv2.setUseOptimized(args.optimized)
    cv2.setNumThreads(args.cv2_threads)
    names = [n for n in sorted(os.listdir(args.folder))
             if n.lower().endswith((".png", ".jpg", ".jpeg"))]
    images = []
    for n in names:
        img = cv2.imread(os.path.join(args.folder, n), cv2.IMREAD_GRAYSCALE)
        if img is None or (args.max_side and max(img.shape) > args.max_side):
            continue
        images.append((n, img))
    if not images:
        sys.exit(f"no readable image in {args.folder}")
    print(f"cv2 {cv2.__version__} ({'optimised' if args.optimized else 'portable'} path, "
          f"{args.cv2_threads} thread(s)), {len(images)} images of {args.folder}")
    print(f"{'detector':18} {'exact':>9} {'cv2 kps':>9} {'kp set':>8} {'desc':>8}")
    all_exact = True
    for name in [d for d in args.detectors.split(",") if d]:
        if name not in DETECTORS:
            sys.exit(f"unknown detector {name}; choose from {', '.join(DETECTORS)}")
        if name == "surf" and not hasattr(cv2, "xfeatures2d"):
            print(f"{'surf':18} skipped: this cv2 has no xfeatures2d (nonfree build)")
            continue
        modes = [("", False)] + ([("+mask", True)] if args.mask else []) \
            + ([("compute", None)] if args.compute and name not in KEYPOINTS_ONLY else [])
        for label, masked in modes:
            cd, vd = create(cv2, name), create(vpr, name)
            exact = total = shared = same = 0
            failed = []
            for n, img in images:
                if masked is None:
                    kps = cd.detect(img, None)
                    a, b = cd.compute(img, kps), vd.compute(img, kps)
                else:
                    m = make_mask(img.shape[1], img.shape[0]) if masked else None
                    a, b = run(cd, name, img, m), run(vd, name, img, m)
                e, t, s, d = compare(a, b)
                exact += e
                total += t
                shared += s
                same += d
                if not e:
                    failed.append(n)
            kp = shared / total if total else 1.0
            desc = (same / shared if shared else 1.0) if name not in KEYPOINTS_ONLY else float("nan")
            tag = f"{name} {label}".strip()
            print(f"{tag:18} {exact:>4}/{len(images):<4} {total:>9} {kp:>8.2%} {desc:>8.2%}"
                  + (f"  not exact: {', '.join(failed[:5])}{' …' if len(failed) > 5 else ''}" if failed else ""))
            all_exact &= not failed
    sys.exit(0 if all_exact else 1)


if __name__ == "__main__":
    main()
