#!/usr/bin/env python3
"""Read and write vpr's reference feature files (`.vprf.gz`, format 1).

The OpenCV references under fixtures/opencv/ hold, for one detector on one
image, OpenCV's keypoints and descriptors. fixtures/opencv/README.md
specifies the format; in short, one gzip stream whose content is, all
little-endian:

    offset  type        field
    0       8 bytes     magic b"VPRFEAT\\0"
    8       u32         format version, 1
    12      u32         CRC-32 (zlib.crc32) of every byte from offset 16 to the end
    16      u32         image width
    20      u32         image height
    24      u32         n, the number of keypoints
    28      u32         descriptor type: 0 none (keypoint-only), 1 u8, 2 f32
    32      u32         descriptor width (values per row; 0 for type 0)
    36      u32         length L of the detector name
    40      L bytes     detector name, UTF-8
    then    7 columns of n values: x, y, size, angle, response (f32),
            octave, class_id (i32), one column after another
    then    n rows of `width` descriptor values (u8 or f32), row-major;
            absent for type 0
and nothing after. Values are OpenCV's own bits: a float is its f32 as
OpenCV computed it, never rounded through text.

Used by tools/opencv_reference.py and tools/gen_orb_primitives.py (writing),
and by the Python package's tests (reading). As a command:

    python3 tools/fixture_io.py convert FILE.json.gz ...   # vpr feature JSON -> .vprf.gz beside it
    python3 tools/fixture_io.py show FILE.vprf.gz ...      # header and first keypoint

`convert` reads vpr's feature JSON (src/features/json.rs), writes the
`.vprf.gz` file, reads it back and checks every value bit for bit against
the JSON before it reports success; it never deletes the JSON.
"""
import gzip
import io
import json
import os
import struct
import sys
import zlib

import numpy as np

MAGIC = b"VPRFEAT\0"
VERSION = 1
HEADER = struct.Struct("<8s8I")
KEYPOINT_FIELDS = [("x", "<f4"), ("y", "<f4"), ("size", "<f4"), ("angle", "<f4"),
                   ("response", "<f4"), ("octave", "<i4"), ("class_id", "<i4")]
DESCRIPTOR_TYPES = {0: None, 1: np.dtype("u1"), 2: np.dtype("<f4")}
EXTENSION = ".vprf.gz"


def read(path):
    """(detector, width, height, keypoints {field: array}, descriptors array or None)."""
    with gzip.open(path, "rb") as f:
        buf = f.read()
    if len(buf) < HEADER.size or buf[:8] != MAGIC:
        raise ValueError(f"{path}: not a vpr reference feature file")
    _, version, crc, width, height, n, kind, cols, name_len = HEADER.unpack_from(buf)
    if version != VERSION:
        raise ValueError(f"{path}: format version {version}, this reader knows {VERSION}")
    if zlib.crc32(buf[16:]) != crc:
        raise ValueError(f"{path}: checksum mismatch")
    if kind not in DESCRIPTOR_TYPES or (kind == 0) != (cols == 0):
        raise ValueError(f"{path}: descriptor type {kind} with width {cols}")
    off = HEADER.size
    detector = buf[off:off + name_len].decode()
    off += name_len
    size = off + 28 * n + (DESCRIPTOR_TYPES[kind].itemsize * n * cols if kind else 0)
    if len(buf) != size:
        raise ValueError(f"{path}: {len(buf)} bytes, the header implies {size}")
    keypoints = {}
    for field, dtype in KEYPOINT_FIELDS:
        keypoints[field] = np.frombuffer(buf, dtype, n, off)
        off += 4 * n
    descriptors = None
    if kind:
        descriptors = np.frombuffer(buf, DESCRIPTOR_TYPES[kind], n * cols, off).reshape(n, cols)
    return detector, width, height, keypoints, descriptors


def encode(detector, width, height, keypoints, descriptors):
    """The decompressed bytes of a file; `keypoints` maps each field to n values,
    `descriptors` is None (keypoint-only) or an (n, width) uint8 or float32 array."""
    n = len(keypoints["x"])
    columns = [np.ascontiguousarray(keypoints[f], dtype=t) for f, t in KEYPOINT_FIELDS]
    if any(len(c) != n for c in columns):
        raise ValueError("keypoint columns of different lengths")
    if descriptors is None:
        kind, cols, body = 0, 0, b""
    else:
        descriptors = np.asarray(descriptors)
        kinds = [k for k, t in DESCRIPTOR_TYPES.items() if t is not None and t == descriptors.dtype]
        if not kinds:
            raise ValueError(f"descriptors of type {descriptors.dtype}, not uint8 or float32")
        kind = kinds[0]
        if descriptors.ndim != 2 or descriptors.shape[0] != n:
            raise ValueError(f"descriptors of shape {descriptors.shape} for {n} keypoints")
        cols = descriptors.shape[1]
        body = np.ascontiguousarray(descriptors, dtype=DESCRIPTOR_TYPES[kind]).tobytes()
    name = detector.encode()
    rest = struct.pack("<6I", width, height, n, kind, cols, len(name)) + name
    rest += b"".join(c.tobytes() for c in columns) + body
    return MAGIC + struct.pack("<2I", VERSION, zlib.crc32(rest)) + rest


def write(path, detector, width, height, keypoints, descriptors):
    """Writes a file atomically; gzip level 9, mtime 0 and no file name, so
    that the same values give the same bytes."""
    raw = io.BytesIO()
    with gzip.GzipFile(filename="", mode="wb", fileobj=raw, mtime=0, compresslevel=9) as gz:
        gz.write(encode(detector, width, height, keypoints, descriptors))
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(raw.getvalue())
    os.replace(tmp, path)


def from_opencv(keypoints):
    """The keypoint columns of a list of cv2.KeyPoint."""
    return {"x": [k.pt[0] for k in keypoints], "y": [k.pt[1] for k in keypoints],
            "size": [k.size for k in keypoints], "angle": [k.angle for k in keypoints],
            "response": [k.response for k in keypoints], "octave": [k.octave for k in keypoints],
            "class_id": [k.class_id for k in keypoints]}


def from_json(doc):
    """(detector, width, height, keypoints, descriptors) of a vpr feature JSON document."""
    kps = doc["keypoints"]
    keypoints = {f: np.array([k[f] for k in kps], np.float64 if t == "<f4" else np.int64)
                 for f, t in KEYPOINT_FIELDS}
    d = doc["descriptors"]
    descriptors = None
    if d is not None and not (d["rows"] == 0 and d["cols"] == 0):
        dtype = {"u8": np.uint8, "f32": np.float32}[d["type"]]
        wide = np.array(d["data"], np.float64 if dtype is np.float32 else np.int64)
        descriptors = wide.astype(dtype).reshape(d["rows"], d["cols"])
        if not (descriptors.astype(wide.dtype) == wide.reshape(descriptors.shape)).all():
            raise ValueError("a descriptor value is not exactly a u8 or an f32")
    for f, t in KEYPOINT_FIELDS:
        if t == "<f4" and not (keypoints[f].astype(np.float32).astype(np.float64) == keypoints[f]).all():
            raise ValueError(f"a keypoint {f} is not exactly an f32")
    return doc["detector"], doc["width"], doc["height"], keypoints, descriptors


def bits(values, dtype):
    """`values` as `dtype` and then as unsigned integers of its width, to compare bit for bit."""
    v = np.ascontiguousarray(values, dtype=dtype)
    return v.view(np.uint32) if v.dtype.itemsize == 4 else v


def same(a, b):
    """Whether two (detector, width, height, keypoints, descriptors) hold the same values, bit for bit."""
    if a[:3] != b[:3] or (a[4] is None) != (b[4] is None):
        return False
    if any(not np.array_equal(bits(a[3][f], t), bits(b[3][f], t)) for f, t in KEYPOINT_FIELDS):
        return False
    return a[4] is None or (a[4].dtype == b[4].dtype
                            and np.array_equal(bits(a[4], a[4].dtype), bits(b[4], b[4].dtype)))


def convert(path):
    if not path.endswith(".json.gz"):
        sys.exit(f"{path}: not a .json.gz feature file")
    with gzip.open(path, "rt") as f:
        values = from_json(json.load(f))
    out = path[: -len(".json.gz")] + EXTENSION
    write(out, *values)
    if not same(read(out), values):
        sys.exit(f"{out}: does not read back as {path}")
    print(f"{path} -> {out}: {len(values[3]['x'])} keypoints, identical")


def show(path):
    detector, width, height, keypoints, descriptors = read(path)
    shape = "none" if descriptors is None else f"{descriptors.dtype} {descriptors.shape}"
    first = {f: keypoints[f][0].item() for f, _ in KEYPOINT_FIELDS} if len(keypoints["x"]) else None
    print(f"{path}: {detector} {width}x{height}, {len(keypoints['x'])} keypoints, descriptors {shape}")
    print(f"  first keypoint {first}")


def main():
    if len(sys.argv) < 3 or sys.argv[1] not in ("convert", "show"):
        sys.exit(__doc__)
    for path in sys.argv[2:]:
        (convert if sys.argv[1] == "convert" else show)(path)


if __name__ == "__main__":
    main()
