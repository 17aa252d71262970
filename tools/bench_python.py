#!/usr/bin/env python3
"""Per-call overhead of the `vpr` Python bindings over the Rust call.

Usage:
    pip install ./python
    python3 tools/bench_python.py [--detector orb] [--image fixtures/images/basketball1.png]
                                  [--repeats 30] [--rounds 7] [--threads 1]

Each round times `repeats` calls of `detectAndCompute(image, None)` from
Python (input check and copy, GIL release, KeyPoint objects, the numpy
descriptor array) and `repeats` `detect_and_compute` calls made from Rust
inside the extension on the same image, pool and detector
(vpr._vpr._rust_call_seconds). Rounds alternate the two; the figure is the
median per-call time of each and their ratio. Quote it with the host
(`lscpu`) and its load (`uptime`).
"""
import argparse
import os
import statistics
import time

import vpr
from vpr import _vpr

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--detector", default="orb")
    p.add_argument("--image", default=os.path.join(ROOT, "fixtures", "images", "basketball1.png"))
    p.add_argument("--repeats", type=int, default=30)
    p.add_argument("--rounds", type=int, default=7)
    p.add_argument("--threads", type=int, default=1, help="setNumThreads (default 1: one core per call)")
    args = p.parse_args()
    vpr.setNumThreads(args.threads)
    img = vpr.imread(args.image)
    det = vpr.Feature2D(args.detector)
    det.detectAndCompute(img, None)
    py_times, rust_times = [], []
    for _ in range(args.rounds):
        for _ in range(args.repeats):
            t = time.perf_counter()
            det.detectAndCompute(img, None)
            py_times.append(time.perf_counter() - t)
        rust_times += _vpr._rust_call_seconds(det.spec, img, args.repeats)
    py, rust = statistics.median(py_times), statistics.median(rust_times)
    kps, _ = det.detectAndCompute(img, None)
    print(f"{args.detector} on {os.path.basename(args.image)} {img.shape[1]}x{img.shape[0]}, {len(kps)} keypoints, "
          f"{args.threads} thread(s), {args.rounds}x{args.repeats} calls each")
    print(f"python {py * 1e3:.3f} ms, rust {rust * 1e3:.3f} ms per call (medians): "
          f"overhead {(py / rust - 1) * 100:+.2f} %")


if __name__ == "__main__":
    main()
