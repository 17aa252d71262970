#!/usr/bin/env python3
"""Write OpenCV 4.10 reference features for every fixture image.

Usage:
    pip install -r tools/requirements.txt
    python3 tools/opencv_reference.py [--detectors orb,fast,...] [--images DIR] [--out DIR]
    python3 tools/opencv_reference.py --compare-optimized
    python3 tools/opencv_reference.py --spec orb:nfeatures=100 [--only graf1,aero1]
    python3 tools/opencv_reference.py --compute --detectors brisk
    python3 tools/opencv_reference.py --images my_images/ --out my_refs/ --json

--spec writes the features of one non-default configuration, given as a vpr
detector spec (NAME:KEY=VALUE,...; keys are the snake_case of the
cv2.*_create() argument names), to fixtures/opencv/params/<spec-dir>/, where
<spec-dir> is the spec with ':' and ',' as '_' and '=' as '-'.

--compute runs OpenCV's compute() on the keypoints of the committed default
reference of each image and writes fixtures/opencv/compute/<detector>/, so
that a descriptor is checked on OpenCV's own keypoints.

For each detector and each PNG of fixtures/images/ this writes
fixtures/opencv/<detector>/<image>.vprf.gz, the reference feature format of
tools/fixture_io.py (specified in fixtures/opencv/README.md: OpenCV's f32
and u8 values as little-endian binary, gzip), with the default parameters
of each cv2.*_create(). --json writes <image>.json.gz in vpr's feature JSON
instead (src/features/json.rs), the format `vpr audit --reference` reads. OpenCV runs single-threaded on its portable code path
(cv2.setNumThreads(1), cv2.setUseOptimized(False)): that is what a build
without IPP/AVX, as on ARM, runs. SURF needs cv2.xfeatures2d from a nonfree
build; without it SURF is skipped with a message.

The gzip streams carry no time stamp and no file name (level 9), so
re-running the script reproduces the committed files byte for byte.

--compare-optimized instead runs every detector both on the portable path and
on the default optimised path (setUseOptimized(True)) and prints how far the
two agree, the figure quoted in README.
"""
import argparse
import gzip
import io
import json
import os
import sys

import cv2
import numpy as np

import fixture_io

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
DETECTORS = ["fast", "orb", "brisk", "akaze", "sift", "surf", "agast"]
# Descriptor (type, width) of each detector, also written when no keypoint was found.
DESCRIPTOR_SHAPE = {"fast": (None, 0), "orb": ("u8", 32), "brisk": ("u8", 64),
                    "akaze": ("u8", 61), "sift": ("f32", 128), "surf": ("f32", 64),
                    "agast": (None, 0)}


# Argument names whose snake_case does not camel-case back to OpenCV's spelling.
IRREGULAR_ARGS = {"wta_k": "WTA_K",
                  # AKAZE_create keeps these in snake_case.
                  "descriptor_type": "descriptor_type", "descriptor_size": "descriptor_size",
                  "descriptor_channels": "descriptor_channels", "max_points": "max_points"}
# Enumerated values, by (detector, key) and then vpr's lower-case name: keyed by
# detector so that two detectors may use the same argument name (FAST's and
# AGAST's `type`) for different enums.
ENUMS = {
    ("orb", "score_type"): {"harris": cv2.ORB_HARRIS_SCORE, "fast": cv2.ORB_FAST_SCORE},
    ("fast", "type"): {"5_8": cv2.FAST_FEATURE_DETECTOR_TYPE_5_8,
                       "7_12": cv2.FAST_FEATURE_DETECTOR_TYPE_7_12,
                       "9_16": cv2.FAST_FEATURE_DETECTOR_TYPE_9_16},
    ("agast", "type"): {"agast_5_8": cv2.AgastFeatureDetector_AGAST_5_8,
                        "agast_7_12d": cv2.AgastFeatureDetector_AGAST_7_12d,
                        "agast_7_12s": cv2.AgastFeatureDetector_AGAST_7_12s,
                        "oast_9_16": cv2.AgastFeatureDetector_OAST_9_16},
    ("akaze", "descriptor_type"): {"mldb": cv2.AKAZE_DESCRIPTOR_MLDB,
                                   "mldb_upright": cv2.AKAZE_DESCRIPTOR_MLDB_UPRIGHT},
    ("akaze", "diffusivity"): {"pm_g1": cv2.KAZE_DIFF_PM_G1, "pm_g2": cv2.KAZE_DIFF_PM_G2,
                               "weickert": cv2.KAZE_DIFF_WEICKERT,
                               "charbonnier": cv2.KAZE_DIFF_CHARBONNIER},
}


def opencv_arg(key):
    if key in IRREGULAR_ARGS:
        return IRREGULAR_ARGS[key]
    head, *rest = key.split("_")
    return head + "".join(w[:1].upper() + w[1:] for w in rest)


def opencv_value(detector, key, text):
    if (detector, key) in ENUMS:
        return ENUMS[(detector, key)][text]
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text)
    except ValueError:
        return float(text)


def parse_spec(spec):
    """`name:key=value,...` -> (name, {opencvArg: value})."""
    name, _, rest = spec.partition(":")
    kwargs = {}
    for item in filter(None, rest.split(",")):
        key, _, value = item.partition("=")
        kwargs[opencv_arg(key)] = opencv_value(name, key, value)
    return name, kwargs


def spec_dir(spec):
    return spec.replace(":", "_").replace(",", "_").replace("=", "-")


def create(name, **kwargs):
    if name == "fast":
        return cv2.FastFeatureDetector_create(**kwargs)
    if name == "agast":
        return cv2.AgastFeatureDetector_create(**kwargs)
    if name == "orb":
        return cv2.ORB_create(**kwargs)
    if name == "brisk":
        return cv2.BRISK_create(**kwargs)
    if name == "akaze":
        return cv2.AKAZE_create(**kwargs)
    if name == "sift":
        return cv2.SIFT_create(**kwargs)
    if name == "surf":
        if not hasattr(cv2, "xfeatures2d"):
            return None
        return cv2.xfeatures2d.SURF_create(**kwargs)
    raise ValueError(name)


def run(name, detector, img):
    if name in ("fast", "agast"):
        return detector.detect(img, None), None
    return detector.detectAndCompute(img, None)


def descriptor_array(name, descriptors):
    """OpenCV's descriptors as an (n, width) array; None for a keypoint-only detector.
    OpenCV returns None when it found no keypoint: then zero rows of the default width."""
    kind, cols = DESCRIPTOR_SHAPE[name]
    if kind is None:
        return None
    if descriptors is None or descriptors.ndim != 2:
        return np.zeros((0, cols), np.uint8 if kind == "u8" else np.float32)
    return descriptors


def write_features(path, name, img, keypoints, descriptors, as_json):
    """One reference: .vprf.gz, or vpr's feature JSON with --json."""
    if as_json:
        text = json.dumps(to_json(name, img, keypoints, descriptors), separators=(",", ":"))
        write_gz(path + ".json.gz", text)
    else:
        fixture_io.write(path + fixture_io.EXTENSION, name, int(img.shape[1]), int(img.shape[0]),
                         fixture_io.from_opencv(keypoints), descriptor_array(name, descriptors))


def to_json(name, img, keypoints, descriptors):
    kind, cols = DESCRIPTOR_SHAPE[name]
    if descriptors is not None and descriptors.ndim == 2 and len(descriptors):
        # Non-default specs may change the width (AKAZE's descriptor_size, SURF's extended).
        cols = int(descriptors.shape[1])
    if kind is None:
        rows = None
    elif descriptors is None:
        rows = []
    elif kind == "u8":
        rows = [[int(v) for v in r] for r in descriptors]
    else:
        rows = [[float(v) for v in r] for r in descriptors]
    return {
        "detector": name,
        "width": int(img.shape[1]),
        "height": int(img.shape[0]),
        "keypoints": [{"x": float(k.pt[0]), "y": float(k.pt[1]), "size": float(k.size),
                       "angle": float(k.angle), "response": float(k.response),
                       "octave": int(k.octave), "class_id": int(k.class_id)}
                      for k in keypoints],
        # Keypoint-only detectors write null (vpr's feature JSON since format 2).
        "descriptors": None if rows is None else {"type": kind, "rows": len(rows), "cols": cols,
                                                  "data": rows},
    }


def write_gz(path, text):
    buf = io.BytesIO()
    with gzip.GzipFile(filename="", mode="wb", fileobj=buf, mtime=0, compresslevel=9) as gz:
        gz.write(text.encode())
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        f.write(buf.getvalue())


def images(folder):
    names = sorted(n for n in os.listdir(folder) if n.endswith(".png"))
    for n in names:
        img = cv2.imread(os.path.join(folder, n), cv2.IMREAD_GRAYSCALE)
        if img is None:
            sys.exit(f"cannot read {n}")
        yield os.path.splitext(n)[0], img


def build_flags():
    info = cv2.getBuildInformation()
    keep = ("CPU/HW features", "Baseline", "requested", "Dispatched code", "IPP", "Parallel framework",
            "Non-free algorithms", "C++ Compiler:", "CPU_BASELINE")
    return [line.strip() for line in info.splitlines() if any(k in line for k in keep)]


def generate_spec(args):
    cv2.setNumThreads(1)
    cv2.setUseOptimized(False)
    name, kwargs = parse_spec(args.spec)
    det = create(name, **kwargs)
    if det is None:
        sys.exit(f"{name}: this OpenCV build has no cv2.xfeatures2d")
    for stem, img in images(args.images):
        if args.only and stem not in args.only:
            continue
        kps, desc = run(name, det, img)
        write_features(os.path.join(args.out, "params", spec_dir(args.spec), stem), name, img, kps,
                       desc, args.json)
        print(f"{args.spec} {stem:14} {len(kps):6} keypoints")


def read_reference_keypoints(path):
    """The keypoints of a reference, as cv2.KeyPoint (float32 fields, exactly)."""
    k = fixture_io.read(path + fixture_io.EXTENSION)[3]
    return [cv2.KeyPoint(*(k[f][i].item() for f in ("x", "y", "size", "angle", "response")),
                         k["octave"][i].item(), k["class_id"][i].item())
            for i in range(len(k["x"]))]


def generate_compute(args):
    cv2.setNumThreads(1)
    cv2.setUseOptimized(False)
    for name in args.detectors:
        det = create(name)
        if det is None or name in ("fast", "agast"):
            continue
        for stem, img in images(args.images):
            if args.only and stem not in args.only:
                continue
            kps = read_reference_keypoints(os.path.join(args.out, name, stem))
            kps, desc = det.compute(img, kps)
            write_features(os.path.join(args.out, "compute", name, stem), name, img, kps, desc,
                           args.json)
            print(f"compute {name:6} {stem:14} {len(kps):6} keypoints")


def generate(args):
    cv2.setNumThreads(1)
    cv2.setUseOptimized(False)
    out = args.out
    done = []
    for name in args.detectors:
        det = create(name)
        if det is None:
            print(f"{name}: skipped, this OpenCV build has no cv2.xfeatures2d (nonfree SURF); "
                  "see README 'Auditing against OpenCV'", file=sys.stderr)
            continue
        for stem, img in images(args.images):
            kps, desc = run(name, det, img)
            write_features(os.path.join(out, name, stem), name, img, kps, desc, args.json)
            print(f"{name:6} {stem:14} {len(kps):6} keypoints")
        done.append(name)
    if done:
        write_version(os.path.join(out, "VERSION"), done)


def build_kind():
    """`nonfree` for an OpenCV built with OPENCV_ENABLE_NONFREE (SURF works), else `wheel`."""
    try:
        cv2.xfeatures2d.SURF_create()
        return "nonfree"
    except (AttributeError, cv2.error):
        return "wheel"


def read_version_blocks(path):
    """VERSION as {kind: [lines]}; a file from before the blocks is one `wheel` block."""
    blocks, kind = {}, "wheel"
    if not os.path.exists(path):
        return blocks
    with open(path) as f:
        for line in f.read().splitlines():
            if line.startswith("[") and line.endswith("]"):
                kind = line[1:-1]
                blocks[kind] = []
            elif line:
                blocks.setdefault(kind, []).append(line)
    return blocks


def write_version(path, done):
    """Records which OpenCV build wrote which detectors' references.

    One block per build ([wheel]: the pip wheel; [nonfree]: an
    OPENCV_ENABLE_NONFREE build from tools/build_opencv_nonfree.sh). The
    block of the running build is rewritten and lists its detectors (those
    of this run added to those it already had); the detectors of this run
    are removed from the other blocks, which are otherwise kept, so
    regenerating SURF with the nonfree build leaves the wheel's lines alone.
    """
    kind = build_kind()
    blocks = read_version_blocks(path)
    detectors = []
    for k, lines in list(blocks.items()):
        for line in lines:
            if line.startswith("detectors: "):
                names = [d for d in line[len("detectors: "):].split(", ") if d]
                if k == kind:
                    detectors = [d for d in names if d not in done]
                else:
                    kept = [d for d in names if d not in done]
                    if not kept:
                        del blocks[k]
                        break
                    blocks[k] = [f"detectors: {', '.join(kept)}" if l == line else l for l in lines]
    detectors += done
    detectors.sort(key=DETECTORS.index)
    lines = [f"opencv {cv2.__version__}",
             "mode: setNumThreads(1), setUseOptimized(False) (portable path)",
             f"detectors: {', '.join(detectors)}"]
    if kind == "nonfree":
        lines.append("source: opencv-contrib-python-headless 4.10.0.84 sdist, built by "
                     "tools/build_opencv_nonfree.sh (OPENCV_ENABLE_NONFREE=ON, WITH_IPP=OFF)")
    lines += [f"build: {line}" for line in build_flags()]
    blocks[kind] = lines
    with open(path, "w") as f:
        for k in ("wheel", "nonfree"):
            if k in blocks:
                f.write(f"[{k}]\n" + "\n".join(blocks[k]) + "\n")


def pair(k0, k1, low16):
    """One-to-one pairs (i, j) within 0.5 px and equal octave, nearest first (as vpr::parity)."""
    grid = {}
    for j, k in enumerate(k1):
        grid.setdefault((int(k.pt[0] // 0.5), int(k.pt[1] // 0.5)), []).append(j)
    mask = 0xFFFF if low16 else -1
    cand = []
    for i, a in enumerate(k0):
        gx, gy = int(a.pt[0] // 0.5), int(a.pt[1] // 0.5)
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                for j in grid.get((gx + dx, gy + dy), []):
                    b = k1[j]
                    d = ((a.pt[0] - b.pt[0]) ** 2 + (a.pt[1] - b.pt[1]) ** 2) ** 0.5
                    if d <= 0.5 and (a.octave & mask) == (b.octave & mask):
                        cand.append((d, i, j))
    cand.sort()
    used0, used1, pairs = set(), set(), []
    for _, i, j in cand:
        if i not in used0 and j not in used1:
            used0.add(i)
            used1.add(j)
            pairs.append((i, j))
    return pairs


def compare(args):
    cv2.setNumThreads(1)
    print("detector image        portable optimised   recall precision identical within-tol")
    for name in args.detectors:
        det = create(name)
        if det is None:
            continue
        for stem, img in images(args.images):
            cv2.setUseOptimized(False)
            k0, d0 = run(name, det, img)
            cv2.setUseOptimized(True)
            k1, d1 = run(name, det, img)
            pairs = pair(k0, k1, name == "sift")
            same = within = 0
            for i, j in pairs:
                if d0 is None or d1 is None:
                    continue
                a, b = d0[i].astype(np.float64), d1[j].astype(np.float64)
                if d0.dtype == np.uint8:
                    dist = int(np.unpackbits(d0[i] ^ d1[j]).sum())
                    ok = dist <= 8
                else:
                    dist = np.linalg.norm(a - b) / max(np.linalg.norm(a), 1e-30)
                    ok = dist <= 0.02
                same += dist == 0
                within += ok
            n = max(len(pairs), 1)
            has_d = d0 is not None and d1 is not None
            # As vpr::parity: an empty side has recall (or precision) 1.
            recall = len(pairs) / len(k0) if k0 else 1.0
            precision = len(pairs) / len(k1) if k1 else 1.0
            print(f"{name:8} {stem:12} {len(k0):8} {len(k1):9} {recall:8.4f} {precision:9.4f} "
                  f"{same / n if has_d else 1:9.4f} {within / n if has_d else 1:10.4f}")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--detectors", default=",".join(DETECTORS))
    p.add_argument("--images", default=os.path.join(ROOT, "fixtures", "images"))
    p.add_argument("--out", default=os.path.join(ROOT, "fixtures", "opencv"))
    p.add_argument("--compare-optimized", action="store_true")
    p.add_argument("--spec", help="one non-default configuration, NAME:KEY=VALUE,...")
    p.add_argument("--compute", action="store_true", help="compute() on the reference keypoints")
    p.add_argument("--only", default="", help="comma-separated image stems (with --spec or --compute)")
    p.add_argument("--json", action="store_true",
                   help="write vpr's feature JSON (.json.gz, for `vpr audit`) instead of .vprf.gz")
    args = p.parse_args()
    args.only = [s for s in args.only.split(",") if s]
    args.detectors = [d for d in args.detectors.split(",") if d]
    unknown = set(args.detectors) - set(DETECTORS)
    if unknown:
        sys.exit(f"unknown detectors: {', '.join(sorted(unknown))}")
    if args.spec:
        generate_spec(args)
    elif args.compute:
        generate_compute(args)
    elif args.compare_optimized:
        compare(args)
    else:
        generate(args)


if __name__ == "__main__":
    main()
