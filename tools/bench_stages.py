#!/usr/bin/env python3
"""Per-stage profile of SIFT or ORB against OpenCV's stages (issue 16).

Ours: `examples/stages.rs` (build with
`cargo build --release --features profile --example stages`), which times
each stage of one `detect_and_compute` (median of --repeat runs per image).

OpenCV 4.10 (cv2.setUseOptimized(True), cv2.setNumThreads(--threads)):
the stages OpenCV exposes are timed by calling the same functions with the
same parameters; the rest are estimated from whole-detector timings.
SIFT (sift.dispatch.cpp):
  base image        timed: convertTo float, resize x2 INTER_LINEAR, GaussianBlur(sig_diff)
  Gaussian pyramid  timed: per octave resize INTER_NEAREST + GaussianBlur(sig[i]) chain
  DoG               timed: cv2.subtract of adjacent layers
  extrema + refinement + orientation   estimated: detect() - (base + pyramid + DoG)
                    (ours computes the DoG rows inside its extrema scan, so the
                    table compares it with OpenCV's DoG + extrema together)
                    (OpenCV computes orientations inside findScaleSpaceExtrema)
  descriptor        estimated: detectAndCompute() - detect()
ORB (orb.cpp):
  pyramid           timed: resize INTER_LINEAR_EXACT chain + copyMakeBorder(REFLECT_101)
  FAST              timed: FastFeatureDetector(20, nonmax, TYPE_9_16).detect per level
  Harris + orientation  estimated: detect() - (pyramid + FAST)
  blur              timed: GaussianBlur((7,7), 2, REFLECT_101) of every level
  BRIEF             estimated: detectAndCompute() - detect() - blur
Stage figures are the sums over images of per-image minima over --repeat
runs (the least disturbed on a shared machine); ours and
OpenCV's are measured image by image, back to back, in the same run.

Usage: python3 tools/bench_stages.py --detector sift|orb [--set broad|fixtures] [--repeat 5]
       [--threads 1] [--markdown] [IMAGE ...]
"""
import argparse
import json
import math
import os
import subprocess
import sys
import time

import cv2
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_vs_opencv as bv  # noqa: E402


def timed(fn, repeat):
    fn()
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t) * 1e3)
    return min(ts)


def sift_stages(img, repeat):
    sift = cv2.SIFT_create()
    n_layers, sigma = 3, 1.6
    k = 2 ** (1.0 / n_layers)
    sig = [sigma] + [math.sqrt((k ** i * sigma) ** 2 - (k ** (i - 1) * sigma) ** 2) for i in range(1, n_layers + 3)]
    sig_diff = math.sqrt(max(sigma * sigma - 0.5 * 0.5 * 4, 0.01))

    def base():
        f = img.astype(np.float32)
        d = cv2.resize(f, (img.shape[1] * 2, img.shape[0] * 2), interpolation=cv2.INTER_LINEAR)
        return cv2.GaussianBlur(d, (0, 0), sig_diff, sigmaY=sig_diff)

    b = base()
    n_oct = int(round(math.log(min(b.shape)) / math.log(2) - 2))

    def pyramid():
        pyr = []
        for o in range(n_oct):
            for i in range(n_layers + 3):
                if o == 0 and i == 0:
                    pyr.append(b)
                elif i == 0:
                    src = pyr[(o - 1) * (n_layers + 3) + n_layers]
                    pyr.append(cv2.resize(src, (src.shape[1] // 2, src.shape[0] // 2),
                                          interpolation=cv2.INTER_NEAREST))
                else:
                    pyr.append(cv2.GaussianBlur(pyr[-1], (0, 0), sig[i], sigmaY=sig[i]))
        return pyr

    pyr = pyramid()

    def dog():
        per = n_layers + 3
        return [cv2.subtract(pyr[o * per + i + 1], pyr[o * per + i])
                for o in range(n_oct) for i in range(n_layers + 2)]

    t_base, t_pyr, t_dog = timed(base, repeat), timed(pyramid, repeat), timed(dog, repeat)
    t_det = timed(lambda: sift.detect(img, None), repeat)
    t_all = timed(lambda: sift.detectAndCompute(img, None), repeat)
    return [("base image", t_base), ("Gaussian pyramid", t_pyr), ("DoG", t_dog),
            ("extrema + refinement + orientation", t_det - t_base - t_pyr - t_dog),
            ("descriptor", t_all - t_det)], t_all


def orb_stages(img, repeat):
    orb = cv2.ORB_create()
    nlevels, scale, border = 8, 1.2, 32
    fast = cv2.FastFeatureDetector_create(20, True, cv2.FAST_FEATURE_DETECTOR_TYPE_9_16)

    def pyramid():
        levels, prev = [], img
        for lv in range(nlevels):
            s = scale ** lv
            w, h = int(round(img.shape[1] / s)), int(round(img.shape[0] / s))
            cur = img if lv == 0 else cv2.resize(prev, (w, h), interpolation=cv2.INTER_LINEAR_EXACT)
            levels.append(cv2.copyMakeBorder(cur, border, border, border, border, cv2.BORDER_REFLECT_101))
            prev = cur
        return levels

    levels = pyramid()
    inner = [lv[border:-border, border:-border] for lv in levels]
    t_pyr = timed(pyramid, repeat)
    t_fast = timed(lambda: [fast.detect(lv, None) for lv in inner], repeat)
    t_blur = timed(lambda: [cv2.GaussianBlur(lv, (7, 7), 2, sigmaY=2, borderType=cv2.BORDER_REFLECT_101)
                            for lv in inner], repeat)
    t_det = timed(lambda: orb.detect(img, None), repeat)
    t_all = timed(lambda: orb.detectAndCompute(img, None), repeat)
    return [("pyramid", t_pyr), ("FAST", t_fast), ("Harris + orientation", t_det - t_pyr - t_fast),
            ("blur", t_blur), ("BRIEF", t_all - t_det - t_blur)], t_all


def ours(exe, detector, path, repeat, threads):
    res = subprocess.run([exe, detector, str(repeat), str(threads), path], capture_output=True, text=True)
    if res.returncode != 0:
        sys.exit(f"{exe} failed:\n{res.stderr}")
    return json.loads(res.stdout.splitlines()[0])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--detector", choices=["sift", "orb"], default="sift")
    ap.add_argument("--set", choices=["broad", "fixtures"], default="broad")
    ap.add_argument("--broad-src", default=bv.BROAD_SRC)
    ap.add_argument("--exe", default=os.path.join(os.path.dirname(__file__), "..", "target", "release",
                                                  "examples", "stages"))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("images", nargs="*")
    args = ap.parse_args()
    paths = args.images
    if not paths:
        root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "target", "bench-broad")
        if args.set == "broad":
            paths = bv.broad_set(args.broad_src, root)
        else:
            src = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "fixtures", "images")
            os.makedirs(root, exist_ok=True)
            for name in bv.PHOTOS:
                p = os.path.join(root, f"fixture_{name}_640x480.png")
                cv2.imwrite(p, cv2.resize(cv2.imread(os.path.join(src, name + ".png"), 0), (640, 480),
                                          interpolation=cv2.INTER_AREA))
                paths.append(p)
    cv2.setUseOptimized(True)
    cv2.setNumThreads(args.threads)
    head = bv.host_line()
    ours_sum, cv_sum, cv_total = {}, {}, 0.0
    for p in paths:
        img = cv2.imread(p, cv2.IMREAD_GRAYSCALE)
        st, tot = (sift_stages if args.detector == "sift" else orb_stages)(img, args.repeat)
        cv_total += tot
        for name, v in st:
            cv_sum[name] = cv_sum.get(name, 0.0) + v
        for name, v in ours(args.exe, args.detector, p, args.repeat, args.threads)["stages"]:
            ours_sum[name] = ours_sum.get(name, 0.0) + v
    # OpenCV groups some of our stages; compare like with like.
    if args.detector == "sift":
        # Ours computes the DoG rows inside the extrema scan: that stage
        # is compared with OpenCV's DoG plus its extrema estimate.
        groups = [("base image", ["base image"]), ("Gaussian pyramid", ["Gaussian pyramid"]),
                  ("DoG + extrema + refinement + orientation",
                   ["DoG + extrema + refinement", "orientation", "sort + dedupe"],
                   ["DoG", "extrema + refinement + orientation"]),
                  ("descriptor", ["descriptor"])]
    else:
        groups = [("pyramid", ["pyramid"]), ("FAST", ["FAST"]), ("Harris + orientation", ["Harris", "orientation"]),
                  ("blur", ["blur"]), ("BRIEF", ["BRIEF"])]
    print(head)
    print(f"{args.detector} stages, {len(paths)} images ({args.set}), threads {args.threads}, "
          f"minimum of {args.repeat} runs per stage and image, summed over images")
    detail = ", ".join(f"{k} {v:.1f}" for k, v in ours_sum.items())
    rows = []
    for name, parts, *cv_parts in groups:
        o = sum(ours_sum.get(x, 0.0) for x in parts)
        c = sum(cv_sum[x] for x in (cv_parts[0] if cv_parts else [name]))
        rows.append((name, o, c, o / c if c > 0 else float("nan")))
    to, tc = sum(r[1] for r in rows), sum(r[2] for r in rows)
    if args.markdown:
        print()
        print("| stage | vpr ms | OpenCV ms | ratio |")
        print("|---|---:|---:|---:|")
        for name, o, c, r in rows:
            print(f"| {name} | {o:.1f} | {c:.1f} | {r:.2f} |")
        print(f"| **total** | **{to:.1f}** | **{tc:.1f}** | **{to / tc:.2f}** |")
        print()
    else:
        for name, o, c, r in rows:
            print(f"{name:<38} {o:>9.1f} {c:>9.1f} {r:>6.2f}")
        print(f"{'total':<38} {to:>9.1f} {tc:>9.1f} {to / tc:>6.2f}")
    print(f"vpr stages in detail (ms): {detail}")
    print(f"OpenCV detectAndCompute total {cv_total:.1f} ms; after: {bv.host_line()}")


if __name__ == "__main__":
    main()
