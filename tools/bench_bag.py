#!/usr/bin/env python3
"""Reading speed of `vpr bag extract --dry-run` against rosbags, same run.

Writes three V4RL-like bags (752x480 mono8 sensor_msgs/Image on
/cam0/image_raw, crops sliding over a 2048x1536 INTER_CUBIC upscale of
fixtures/images/aero1.png) with the
rosbags writer: chunk compression none, bz2 and lz4. Then, alternating the
two readers, `--repeat` times each:

- rosbags: `Reader.messages()` on the topic, `deserialize_ros1` to a
  sensor_msgs/Image, and the gray frame as a contiguous numpy array
  (`data.reshape(h, step)[:, :w]`, copied), timed in-process;
- vpr: `vpr bag extract BAG --topic /cam0/image_raw --dry-run` (read, decompress,
  decode every frame to a gray image, no PNG), its own reported wall time
  (process start-up excluded, as for python).

Throughput is MB (10^6 bytes) of gray frames delivered per second; the
minimum time of the repeats is used (the least disturbed by other load) and
the median is printed beside it.

    python3 tools/bench_bag.py [--frames 150] [--repeat 5] [--size 752x480] [--vpr target/release/vpr]
"""

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

import cv2
import numpy as np
from rosbags.rosbag1 import Reader, Writer
from rosbags.typesys import Stores, get_typestore

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TOPIC = "/cam0/image_raw"
W, H = 752, 480
TS = get_typestore(Stores.ROS1_NOETIC)
Image = TS.types["sensor_msgs/msg/Image"]
Header = TS.types["std_msgs/msg/Header"]
Time = TS.types["builtin_interfaces/msg/Time"]


def write_bag(path, compression, frames, w=None, h=None):
    W_, H_ = w or W, h or H
    aero = cv2.imread(os.path.join(ROOT, "fixtures", "images", "aero1.png"), cv2.IMREAD_GRAYSCALE)
    src = cv2.resize(aero, (2048, 1536), interpolation=cv2.INTER_CUBIC)
    w = Writer(path)
    if compression != "none":
        w.set_compression({"bz2": Writer.CompressionFormat.BZ2, "lz4": Writer.CompressionFormat.LZ4}[compression])
    with w:
        conn = w.add_connection(TOPIC, Image.__msgtype__, typestore=TS)
        for i in range(frames):
            x, y = (7 * i) % (src.shape[1] - W_), (3 * i) % (src.shape[0] - H_)
            g = np.ascontiguousarray(src[y:y + H_, x:x + W_])
            t = 1_700_000_000 * 10**9 + i * 50_000_000
            msg = Image(header=Header(seq=i, stamp=Time(sec=t // 10**9, nanosec=t % 10**9), frame_id="cam0"),
                        height=H_, width=W_, encoding="mono8", is_bigendian=0, step=W_,
                        data=np.frombuffer(g.tobytes(), dtype=np.uint8))
            w.write(conn, t, TS.serialize_ros1(msg, Image.__msgtype__))


def read_rosbags(path):
    start = time.perf_counter()
    n = pixels = 0
    with Reader(path) as r:
        conns = [c for c in r.connections if c.topic == TOPIC]
        for conn, _, raw in r.messages(connections=conns):
            msg = TS.deserialize_ros1(raw, conn.msgtype)
            gray = np.ascontiguousarray(msg.data.reshape(msg.height, msg.step)[:, :msg.width])
            n += 1
            pixels += gray.size
    return time.perf_counter() - start, n, pixels


def read_vpr(exe, path):
    out = subprocess.run([exe, "bag", "extract", path, "--topic", TOPIC, "--dry-run"],
                         check=True, capture_output=True, text=True).stdout
    m = re.search(r"dry run: (\d+) frames .* ([0-9.]+) MB of gray pixels; .* in ([0-9.]+) s", out)
    assert m, out
    return float(m.group(3)), int(m.group(1)), float(m.group(2)) * 1e6


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--size", default=f"{W}x{H}", help="frame size WxH (default V4RL's 752x480)")
    ap.add_argument("--vpr", default=os.path.join(ROOT, "target", "release", "vpr"))
    args = ap.parse_args()
    if not os.access(args.vpr, os.X_OK):
        sys.exit(f"{args.vpr}: build it first (cargo build --release)")
    w, h = (int(v) for v in args.size.split("x"))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for comp in ("none", "bz2", "lz4"):
            path = os.path.join(tmp, f"{comp}.bag")
            write_bag(path, comp, args.frames, w, h)
            py, rs = [], []
            for _ in range(args.repeat):
                t, n, px = read_rosbags(path)
                py.append(t)
                t2, n2, _ = read_vpr(args.vpr, path)
                rs.append(t2)
                assert n == n2, (n, n2)
            mb = px / 1e6
            rows.append((comp, os.path.getsize(path) / 1e6, n, mb, min(py), statistics.median(py),
                         min(rs), statistics.median(rs)))
    print(f"{args.frames} frames {w}x{h} mono8; min (median) of {args.repeat} runs; MB/s of gray frames delivered")
    print("| chunks | bag MB | frames | rosbags MB/s | vpr MB/s | vpr / rosbags |")
    print("|---|---|---|---|---|---|")
    for comp, size, n, mb, pmin, pmed, rmin, rmed in rows:
        print(f"| {comp} | {size:.1f} | {n} | {mb / pmin:.0f} ({mb / pmed:.0f}) | {mb / rmin:.0f} ({mb / rmed:.0f}) "
              f"| {pmin / rmin:.1f}× ({pmed / rmed:.1f}×) |")


if __name__ == "__main__":
    main()
