#!/usr/bin/env python3
"""Fixtures for tests/geometry_opencv.rs: point correspondences with planted
outliers, and what OpenCV 4.10's findHomography / findFundamentalMat make of
them (model and inlier mask).

    pip install opencv-python-headless==4.10.0.84
    python3 tools/gen_geometry_fixtures.py   # writes fixtures/geometry/*.json

The points are drawn from numpy's PCG64 with fixed seeds, rounded to 1/64 px
so the JSON round-trips exactly. Each fixture lists OpenCV's inliers and the
planted outliers (the correspondences replaced by uniform random points).
"""
import json
import os

import cv2
import numpy as np

OUT = os.path.join(os.path.dirname(__file__), "..", "fixtures", "geometry")


def q(a):
    return np.round(np.asarray(a, dtype=np.float64) * 64.0) / 64.0


def homography_case(seed, n, outlier_ratio, noise):
    rng = np.random.default_rng(seed)
    a = rng.uniform(-0.4, 0.4)
    s = rng.uniform(0.8, 1.2)
    h = np.array(
        [
            [s * np.cos(a), -s * np.sin(a), rng.uniform(-60, 60)],
            [s * np.sin(a), s * np.cos(a), rng.uniform(-60, 60)],
            [rng.uniform(-3e-4, 3e-4), rng.uniform(-3e-4, 3e-4), 1.0],
        ]
    )
    src = q(np.column_stack([rng.uniform(0, 752, n), rng.uniform(0, 480, n)]))
    p = np.column_stack([src, np.ones(n)]) @ h.T
    dst = p[:, :2] / p[:, 2:]
    dst += rng.normal(0, noise, dst.shape)
    bad = rng.random(n) < outlier_ratio
    dst[bad] = np.column_stack([rng.uniform(0, 752, bad.sum()), rng.uniform(0, 480, bad.sum())])
    dst = q(dst)
    model, mask = cv2.findHomography(src, dst, cv2.RANSAC, 3.0, maxIters=2000, confidence=0.995)
    return src, dst, model, mask, bad


def fundamental_case(seed, n, outlier_ratio, noise):
    rng = np.random.default_rng(seed)
    x = np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-1.5, 1.5, n), rng.uniform(4, 10, n)])
    yaw = rng.uniform(-0.2, 0.2)
    r = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
    t = np.array([rng.uniform(0.3, 1.0), rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2)])
    k = np.array([[455.0, 0, 376.5], [0, 455.0, 240.5], [0, 0, 1]])
    p1 = x @ k.T
    p2 = (x @ r.T + t) @ k.T
    src = p1[:, :2] / p1[:, 2:] + rng.normal(0, noise, (n, 2))
    dst = p2[:, :2] / p2[:, 2:] + rng.normal(0, noise, (n, 2))
    bad = rng.random(n) < outlier_ratio
    dst[bad] = np.column_stack([rng.uniform(0, 752, bad.sum()), rng.uniform(0, 480, bad.sum())])
    src, dst = q(src), q(dst)
    model, mask = cv2.findFundamentalMat(src, dst, cv2.FM_RANSAC, 3.0, 0.99, 1000)
    return src, dst, model, mask, bad


def write(name, kind, case):
    src, dst, model, mask, bad = case
    doc = {
        "generator": "tools/gen_geometry_fixtures.py",
        "opencv": cv2.__version__,
        "kind": kind,
        "threshold": 3.0,
        "src": src.tolist(),
        "dst": dst.tolist(),
        "model": model.reshape(-1).tolist(),
        "inliers": [int(i) for i in np.flatnonzero(mask.ravel())],
        "planted_outliers": [int(i) for i in np.flatnonzero(bad)],
    }
    with open(os.path.join(OUT, name), "w") as f:
        json.dump(doc, f, separators=(",", ":"))
        f.write("\n")


def main():
    os.makedirs(OUT, exist_ok=True)
    for i, (n, out, noise) in enumerate([(60, 0.2, 0.3), (200, 0.5, 0.5), (400, 0.7, 0.8)]):
        write(f"homography_{i}.json", "homography", homography_case(100 + i, n, out, noise))
    for i, (n, out, noise) in enumerate([(80, 0.2, 0.3), (250, 0.4, 0.5)]):
        write(f"fundamental_{i}.json", "fundamental", fundamental_case(200 + i, n, out, noise))


if __name__ == "__main__":
    main()
