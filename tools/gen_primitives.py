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


def main():
    cv2.setNumThreads(1)
    cv2.setUseOptimized(False)
    src = cv2.imread(os.path.join(OUT, "resize_src.png"), cv2.IMREAD_GRAYSCALE)
    if src is None:
        sys.exit("missing fixtures/opencv/primitives/resize_src.png (tools/gen_orb_primitives.py)")
    write_gz("integral.json.gz", integral_cases(src))


if __name__ == "__main__":
    main()
