#!/usr/bin/env python3
"""Writes the ROS bag fixtures of tests/bag.rs with an independent writer.

The bags are written by the pure-Python `rosbags` package (not by vpr), from
crops of the fixture photographs in fixtures/images/. Next to them, the
expected gray frames are written by OpenCV, so the Rust reader is checked
against two independent implementations: rosbags' serialization and chunking,
and OpenCV's colour and depth conversions.

    pip install rosbags lz4 opencv-python-headless
    python3 scripts/make_bag_fixtures.py        # rewrites fixtures/bags/

Output (about 0.5 MB in all):
    fixtures/bags/<name>.bag
    fixtures/bags/expected/<name>/<topic with '/' as '_'>/frame_NNNNNN.png
        the gray frame, as OpenCV converts the message's pixels:
        mono8 as is; bgr8/rgb8/bgra8 cv2.cvtColor(..., COLOR_*2GRAY);
        mono16 cv2.convertScaleAbs(v, alpha=255/65535), cv_bridge's
        convertTo(CV_8U, 255/65535) for mono16 -> mono8.
        For a JPEG CompressedImage the expected frame is the JPEG file itself
        (frame_NNNNNN.jpg): the JPEG decoders of vpr (zune-jpeg) and OpenCV
        (libjpeg-turbo) may differ by one gray level, so the test checks that
        the bag reader decodes exactly as vpr decodes that file.
    fixtures/bags/manifest.json
        per bag: compression, lz4 frame style, whether indexed, and per topic
        its type, encoding, frame count, header stamps (ns) and expected files.

Bags (frames are 97x71 crops, odd sizes to catch row-step errors):
    none_mono8      none, mono8 with 3 bytes of row padding (step = 100), 2 chunks
    bz2_bgr8        bz2, bgr8
    lz4_rgb8        lz4 as rosbags writes it (python lz4.frame: linked blocks,
                    content size, no checksum)
    roslz4_mono16   lz4 as ROS's roslz4 writes it (independent blocks, content
                    checksum, no content size, 4 MiB blocks), mono16 little-
                    and big-endian on two topics
    compressed      CompressedImage, PNG and JPEG
    mixed_topics    an image topic, a bgra8 topic and a non-image topic (Imu),
                    interleaved, 3 chunks
    noindex_mono8   a bag that was never closed: chunks and their index data,
                    no connection/chunk-info index, index_pos = 0
"""

import json
import os
import shutil
import sys

import cv2
import lz4.frame
import numpy as np
from rosbags.rosbag1 import Writer
from rosbags.typesys import Stores, get_typestore

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "fixtures", "bags")
W, H = 97, 71
T0 = 1_700_000_000 * 10**9
PERIOD = 50_000_000  # 20 Hz
STAMP_LAG = 2_000_000  # header.stamp = receipt time - 2 ms: the two must not be confused

TS = get_typestore(Stores.ROS1_NOETIC)
Image = TS.types["sensor_msgs/msg/Image"]
CompressedImage = TS.types["sensor_msgs/msg/CompressedImage"]
Imu = TS.types["sensor_msgs/msg/Imu"]
Header = TS.types["std_msgs/msg/Header"]
Time = TS.types["builtin_interfaces/msg/Time"]
Quaternion = TS.types["geometry_msgs/msg/Quaternion"]
Vector3 = TS.types["geometry_msgs/msg/Vector3"]

PHOTOS = ["graf1", "leuvenA", "building", "aero1", "baboon", "box"]


def photo(name):
    img = cv2.imread(os.path.join(ROOT, "fixtures", "images", name + ".png"), cv2.IMREAD_GRAYSCALE)
    assert img is not None, name
    return img


def crop(i, dx=0, dy=0):
    """Frame i's gray crop: photograph i mod 6, shifted along with i."""
    img = photo(PHOTOS[i % len(PHOTOS)])
    x, y = 40 + 23 * i + dx, 30 + 11 * i + dy
    out = np.ascontiguousarray(img[y:y + H, x:x + W])
    assert out.shape == (H, W), (PHOTOS[i % len(PHOTOS)], x, y)
    return out


def colour(i):
    """A BGR frame whose three planes are three different crops."""
    return np.dstack([crop(i), crop(i, 31, 17), crop(i, 61, 37)])


def header(seq, t):
    s = t - STAMP_LAG
    return Header(seq=seq, stamp=Time(sec=s // 10**9, nanosec=s % 10**9), frame_id="cam0")


def image_msg(seq, t, pixels, encoding, step=None, big_endian=False):
    h, w = pixels.shape[:2]
    raw = pixels.astype(">u2" if big_endian else "<u2").tobytes() if pixels.dtype == np.uint16 else pixels.tobytes()
    row = len(raw) // h
    step = step or row
    rows = [raw[y * row:(y + 1) * row] + b"\xee" * (step - row) for y in range(h)]
    data = np.frombuffer(b"".join(rows), dtype=np.uint8)
    return Image(header=header(seq, t), height=h, width=w, encoding=encoding,
                 is_bigendian=int(big_endian), step=step, data=data)


def imu_msg(seq, t):
    z = np.zeros(9, dtype=np.float64)
    return Imu(header=header(seq, t), orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
               orientation_covariance=z, angular_velocity=Vector3(x=0.1, y=0.0, z=0.0),
               angular_velocity_covariance=z, linear_acceleration=Vector3(x=0.0, y=0.0, z=9.81),
               linear_acceleration_covariance=z)


class Fixture:
    """One bag: its writer, its topics and their expected frames."""

    def __init__(self, name, compression="none", lz4_style=None, chunk_threshold=None):
        self.name, self.compression, self.lz4_style = name, compression, lz4_style
        self.path = os.path.join(OUT, name + ".bag")
        self.writer = Writer(self.path)
        if compression == "bz2":
            self.writer.set_compression(Writer.CompressionFormat.BZ2)
        elif compression == "lz4":
            self.writer.set_compression(Writer.CompressionFormat.LZ4)
            if lz4_style == "roslz4":
                self.writer.compressor = lambda x: lz4.frame.compress(
                    x, block_size=lz4.frame.BLOCKSIZE_MAX4MB, block_linked=False,
                    content_checksum=True, store_size=False)
        if chunk_threshold is not None:
            self.writer.chunk_threshold = chunk_threshold
        self.writer.open()
        self.topics, self.conns = {}, {}
        self.indexed = True

    def topic(self, topic, msgtype, encoding=None):
        self.conns[topic] = self.writer.add_connection(topic, msgtype, typestore=TS)
        self.topics[topic] = {"topic": topic, "type": msgtype.replace("/msg/", "/"),
                              "encoding": encoding, "stamps_ns": [], "expected": []}

    def write(self, topic, t, msg, expected=None, ext="png"):
        entry = self.topics[topic]
        self.writer.write(self.conns[topic], t, TS.serialize_ros1(msg, msg.__msgtype__))
        entry["stamps_ns"].append(t - STAMP_LAG)
        if expected is None:
            return
        rel = os.path.join("expected", self.name, topic.strip("/").replace("/", "_"),
                           f"frame_{len(entry['expected']):06}.{ext}")
        path = os.path.join(OUT, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        if ext == "png":
            assert cv2.imwrite(path, expected)
        else:
            open(path, "wb").write(expected)
        entry["expected"].append(rel)

    def close(self, with_index=True):
        if with_index:
            self.writer.close()
        else:
            # What a recorder killed before closing leaves: every chunk and
            # its index data records are on disk, the index is not, and the
            # bag header still says index_pos = 0.
            for chunk in list(self.writer.chunks):
                if chunk.pos == -1:
                    self.writer.write_chunk(chunk)
            self.writer.abort()
            self.indexed = False
        return {"bag": self.name + ".bag", "compression": self.compression,
                "lz4_style": self.lz4_style, "indexed": self.indexed,
                "topics": [dict(t, frames=len(t["stamps_ns"])) for t in self.topics.values()]}


def main():
    if os.path.isdir(OUT):
        shutil.rmtree(OUT)
    os.makedirs(OUT)
    manifest = []
    cam = "/cam0/image_raw"

    f = Fixture("none_mono8", chunk_threshold=2 * W * H)
    f.topic(cam, Image.__msgtype__, "mono8")
    for i in range(4):
        g = crop(i)
        f.write(cam, T0 + i * PERIOD, image_msg(i, T0 + i * PERIOD, g, "mono8", step=W + 3), g)
    manifest.append(f.close())

    f = Fixture("bz2_bgr8", "bz2")
    f.topic(cam, Image.__msgtype__, "bgr8")
    for i in range(3):
        bgr = colour(i)
        f.write(cam, T0 + i * PERIOD, image_msg(i, T0 + i * PERIOD, bgr, "bgr8"),
                cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))
    manifest.append(f.close())

    f = Fixture("lz4_rgb8", "lz4", "lz4.frame")
    f.topic(cam, Image.__msgtype__, "rgb8")
    for i in range(3):
        rgb = colour(i + 3)
        f.write(cam, T0 + i * PERIOD, image_msg(i, T0 + i * PERIOD, rgb, "rgb8"),
                cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
    manifest.append(f.close())

    f = Fixture("roslz4_mono16", "lz4", "roslz4")
    f.topic(cam, Image.__msgtype__, "mono16")
    f.topic("/cam1/image_raw", Image.__msgtype__, "mono16")
    for i in range(3):
        t = T0 + i * PERIOD
        v = crop(i).astype(np.uint16) * 256 + crop(i, 5, 9)  # all 16 bits in use
        f.write(cam, t, image_msg(i, t, v, "mono16"), cv2.convertScaleAbs(v, alpha=255 / 65535))
        if i < 2:
            v = crop(i + 2).astype(np.uint16) * 256 + crop(i, 9, 5)
            f.write("/cam1/image_raw", t + 1000, image_msg(i, t + 1000, v, "mono16", big_endian=True),
                    cv2.convertScaleAbs(v, alpha=255 / 65535))
    manifest.append(f.close())

    f = Fixture("compressed")
    topic = cam + "/compressed"
    f.topic(topic, CompressedImage.__msgtype__, None)
    for i in range(4):
        t = T0 + i * PERIOD
        g = crop(i)
        ext = "png" if i % 2 == 0 else "jpg"
        ok, enc = cv2.imencode("." + ext, g, [cv2.IMWRITE_JPEG_QUALITY, 90] if ext == "jpg" else [])
        assert ok
        enc = enc.tobytes()
        msg = CompressedImage(header=header(i, t), format="mono8; " + ("png" if ext == "png" else "jpeg") + " compressed ",
                              data=np.frombuffer(enc, dtype=np.uint8))
        f.write(topic, t, msg, g if ext == "png" else enc, ext)
    manifest.append(f.close())

    f = Fixture("mixed_topics", chunk_threshold=3 * W * H)
    f.topic("/imu0", Imu.__msgtype__)
    f.topic(cam, Image.__msgtype__, "mono8")
    f.topic("/cam1/image_raw", Image.__msgtype__, "bgra8")
    for i in range(4):
        t = T0 + i * PERIOD
        for k in range(5):
            f.write("/imu0", t + k * PERIOD // 5, imu_msg(5 * i + k, t + k * PERIOD // 5))
        g = crop(i + 1)
        f.write(cam, t + 7, image_msg(i, t + 7, g, "mono8"), g)
        if i < 2:
            bgra = np.dstack([colour(i + 2), np.full((H, W), 200, np.uint8)])
            f.write("/cam1/image_raw", t + 9, image_msg(i, t + 9, bgra, "bgra8"),
                    cv2.cvtColor(bgra, cv2.COLOR_BGRA2GRAY))
    manifest.append(f.close())

    f = Fixture("noindex_mono8", chunk_threshold=2 * W * H)
    f.topic(cam, Image.__msgtype__, "mono8")
    for i in range(3):
        g = crop(i + 2)
        f.write(cam, T0 + i * PERIOD, image_msg(i, T0 + i * PERIOD, g, "mono8"), g)
    manifest.append(f.close(with_index=False))

    with open(os.path.join(OUT, "manifest.json"), "w", encoding="utf-8") as out:
        json.dump(manifest, out, indent=1)
        out.write("\n")
    total = sum(os.path.getsize(os.path.join(d, n)) for d, _, ns in os.walk(OUT) for n in ns)
    for m in manifest:
        size = os.path.getsize(os.path.join(OUT, m["bag"]))
        print(f"{m['bag']:<22} {size:>7} B  {m['compression']:<4} indexed={m['indexed']}  "
              + ", ".join(f"{t['topic']} {t['encoding'] or t['type']} x{t['frames']}" for t in m["topics"]))
    print(f"fixtures/bags: {total} bytes in all")
    if total > 1 << 20:
        sys.exit("fixtures/bags exceeds 1 MB")


if __name__ == "__main__":
    main()
