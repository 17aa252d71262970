#!/usr/bin/env python3
"""Write the OpenCV 4.10 references of the shared image primitives (tests/primitives.rs).

Usage: python3 tools/gen_primitives.py

Inputs are crops of fixtures/opencv/primitives/resize_src.png (the top-left
64x48 pixels of fixtures/images/box.png, written by tools/gen_orb_primitives.py):
CROPS below, from 1x1 to the whole 64x48 photo crop. A float input is made from
the 8-bit crop as float32((v - 100) / 7) (one exact subtraction, one correctly
rounded division: the same bits in numpy and in Rust).

Each primitive family goes to one gzip JSON file in fixtures/opencv/primitives/,
a list of cases:
  {"op": ..., "crop": [x, y, w, h], "input": "u8" | "f32", <parameters>,
   "out": {"dtype": "u8"|"i16"|"i32"|"f32"|"f64", "width": W, "height": H,
           "data": [...]            # outputs of at most FULL_LIMIT values, or
           "rows_crc32": [...]}}    # CRC-32 of each row's little-endian bytes
Floats are stored as their IEEE bit patterns (u32 / u64 integers), so the
comparison is bit for bit; a failing test names the first differing value,
or for large outputs the first differing row.

OpenCV runs single-threaded on its portable path (cv2.setNumThreads(1),
cv2.setUseOptimized(False)), as for the other references. The gzip streams carry
no time stamp, so re-running reproduces the files byte for byte.
"""
import gzip
import io
import json
import os
import sys
import zlib

import cv2
import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
OUT = os.path.join(ROOT, "fixtures", "opencv", "primitives")
# (x, y, w, h) inside the 64x48 source.
CROPS = [(10, 10, 1, 1), (5, 7, 3, 5), (20, 11, 17, 13), (31, 0, 33, 48), (0, 0, 64, 48)]
FULL_LIMIT = 256

BORDERS = {
    "reflect101": cv2.BORDER_REFLECT_101,
    "replicate": cv2.BORDER_REPLICATE,
    "constant": cv2.BORDER_CONSTANT,
    "reflect": cv2.BORDER_REFLECT,
}


def write_gz(name, cases):
    text = json.dumps(cases, separators=(",", ":"))
    buf = io.BytesIO()
    with gzip.GzipFile(filename="", mode="wb", fileobj=buf, mtime=0, compresslevel=9) as gz:
        gz.write(text.encode())
    with open(os.path.join(OUT, name), "wb") as f:
        f.write(buf.getvalue())


def encode(arr):
    """An output array as the JSON record described in the module doc."""
    arr = np.ascontiguousarray(arr)
    dtype = {np.uint8: "u8", np.int16: "i16", np.int32: "i32",
             np.float32: "f32", np.float64: "f64"}[arr.dtype.type]
    h, w = arr.shape
    rec = {"dtype": dtype, "width": int(w), "height": int(h)}
    le = arr.astype(arr.dtype.newbyteorder("<"))
    if arr.size <= FULL_LIMIT:
        if dtype == "f32":
            rec["data"] = [int(v) for v in le.view("<u4").ravel()]
        elif dtype == "f64":
            rec["data"] = [int(v) for v in le.view("<u8").ravel()]
        else:
            rec["data"] = [int(v) for v in arr.ravel()]
    else:
        rec["rows_crc32"] = [zlib.crc32(le[y].tobytes()) for y in range(h)]
    return rec


def crop(src, c, kind):
    x, y, w, h = c
    a = src[y:y + h, x:x + w].copy()
    if kind == "f32":
        a = (a.astype(np.float32) - np.float32(100)) / np.float32(7)
    return a


def integral_cases(src):
    cases = []
    for c in CROPS:
        s, sq = cv2.integral2(crop(src, c, "u8"), sdepth=cv2.CV_32S, sqdepth=cv2.CV_64F)
        cases.append({"op": "integral", "crop": list(c), "input": "u8",
                      "out": encode(s), "out_sq": encode(sq)})
    return cases


# Extra crops with sizes that divide: exact 2x and 3x reductions.
AREA_CROPS = CROPS + [(3, 3, 18, 14), (7, 9, 26, 20), (0, 0, 48, 36)]


def area_sizes(w, h):
    """Destination sizes for INTER_AREA: BRISK's 2/3 and 1/2, AKAZE's halving,
    SURF's 20x20 window, a third, upscales, a mixed up/down size, 1x1."""
    sizes = [(2 * w // 3, 2 * h // 3), (w // 2, h // 2), (20, 20), (w // 3, h // 3),
             (2 * w + 1, 2 * h + 1), (3 * w, 3 * h), (w + 3, h - 2), (w - 1, 2 * h), (1, 1)]
    out = []
    for dw, dh in sizes:
        d = (max(1, dw), max(1, dh))
        if d not in out:
            out.append(d)
    return out


def resize_area_cases(src):
    cases = []
    for c in AREA_CROPS:
        for kind in ("u8", "f32"):
            img = crop(src, c, kind)
            for dw, dh in area_sizes(c[2], c[3]):
                out = cv2.resize(img, (dw, dh), interpolation=cv2.INTER_AREA)
                cases.append({"op": "resize_area", "crop": list(c), "input": kind,
                              "size": [dw, dh], "out": encode(out.reshape(dh, dw))})
    return cases


# (dx, dy, ksize); ksize -1 is cv2.Scharr.
DERIVS = [(1, 0, 3), (0, 1, 3), (1, 0, 1), (0, 1, 1), (1, 1, 3), (2, 0, 3), (0, 2, 5),
          (1, 0, 5), (0, 1, 7), (1, 1, 5), (1, 0, -1), (0, 1, -1)]
DERIVS_OTHER_BORDERS = [(1, 0, 3), (0, 1, 3), (0, 2, 5), (1, 0, 7), (1, 0, -1), (0, 1, -1)]
# (scale, delta) per input kind; 8-bit Sobel is exact only with integers.
DERIV_SCALES = {"u8": [(1, 0), (2, 5)], "f32": [(1, 0), (0.25, 3.5), (0.1, 0)]}


def deriv_cases(src):
    cases = []
    for c in CROPS:
        for bname, b in BORDERS.items():
            derivs = DERIVS if bname == "reflect101" else DERIVS_OTHER_BORDERS
            for kind in ("u8", "f32"):
                img = crop(src, c, kind)
                ddepth = cv2.CV_16S if kind == "u8" else cv2.CV_32F
                for dx, dy, k in derivs:
                    scales = DERIV_SCALES[kind] if (bname == "reflect101" or (dx, dy, k) == (1, 0, 3)) else [(1, 0)]
                    for scale, delta in scales:
                        if k == -1:
                            out = cv2.Scharr(img, ddepth, dx, dy, scale=scale, delta=delta, borderType=b)
                        else:
                            out = cv2.Sobel(img, ddepth, dx, dy, ksize=k, scale=scale, delta=delta, borderType=b)
                        cases.append({"op": "scharr" if k == -1 else "sobel", "crop": list(c), "input": kind,
                                      "dx": dx, "dy": dy, "ksize": k, "scale": scale, "delta": delta,
                                      "border": bname, "out": encode(out.reshape(img.shape))})
    return cases


# (kx, ky, delta): the special-cased symmetric taps, antisymmetric, general
# odd and even kernels, a long one and 1-tap ones.
SEP_KERNELS = [
    ([1, 2, 1], [1, -2, 1], 0),
    ([-1, 0, 1], [1, 0, -2, 0, 1], 0),
    ([0.2, 0.5, 0.3], [-0.5, 0, 0.5], 1.5),
    ([-1, -2, 0, 2, 1], [0.1, 0.8, 0.1], 0),
    ([-1, 1], [0.25, 0.25, 0.25, 0.25], 0),
    ([0.05, 0.1, 0.2, 0.3, 0.2, 0.1, 0.05], [0.1, 0.2, 0.3, 0.2, 0.1, 0.05, 0.02, 0.02, 0.01], -2),
    ([2.5], [1], 0),
    ([1], [3, 10, 3], 0.25),
    ([0.3, 0.4, 0.3], [-1, 0, 1], 0),
    ([-2, 1, 0, 1, -2], [2, 1, 2], 0),
]


def sep_filter_cases(src):
    cases = []
    for c in CROPS:
        img = crop(src, c, "f32")
        for bname, b in BORDERS.items():
            for kx, ky, delta in SEP_KERNELS:
                kxa = np.array(kx, np.float32)
                kya = np.array(ky, np.float32)
                out = cv2.sepFilter2D(img, cv2.CV_32F, kxa, kya, delta=delta, borderType=b)
                cases.append({"op": "sep_filter2d", "crop": list(c), "input": "f32",
                              "kx": [int(v) for v in kxa.view("<u4")],
                              "ky": [int(v) for v in kya.view("<u4")],
                              "delta": delta, "border": bname, "out": encode(out.reshape(img.shape))})
    return cases


def solve_cases():
    """cv2.solve(A, b, DECOMP_LU) on float32 2x2 and 3x3 systems: random ones,
    ill-conditioned ones and singular ones (x is null where solve fails)."""
    rng = np.random.default_rng(9)
    cases = []
    for n in (2, 3):
        for i in range(60):
            a = rng.normal(0, 10 ** rng.uniform(-3, 3), (n, n)).astype(np.float32)
            if i % 10 == 1:
                a[n - 1] = a[0] * np.float32(1 + 1e-6)
            if i % 10 == 2:
                a[n - 1] = a[0]
            b = rng.normal(0, 10 ** rng.uniform(-3, 3), (n, 1)).astype(np.float32)
            ok, x = cv2.solve(a, b, flags=cv2.DECOMP_LU)
            bits = lambda v: [int(u) for u in np.ascontiguousarray(v, np.float32).ravel().view("<u4")]
            cases.append({"op": "solve", "n": n, "a": bits(a), "b": bits(b),
                          "x": bits(x) if ok else None})
    return cases


def main():
    cv2.setNumThreads(1)
    cv2.setUseOptimized(False)
    src = cv2.imread(os.path.join(OUT, "resize_src.png"), cv2.IMREAD_GRAYSCALE)
    if src is None:
        sys.exit("missing fixtures/opencv/primitives/resize_src.png (tools/gen_orb_primitives.py)")
    write_gz("integral.json.gz", integral_cases(src))
    write_gz("resize_area.json.gz", resize_area_cases(src))
    write_gz("deriv.json.gz", deriv_cases(src))
    write_gz("sep_filter.json.gz", sep_filter_cases(src))
    write_gz("solve.json.gz", solve_cases())


if __name__ == "__main__":
    main()
