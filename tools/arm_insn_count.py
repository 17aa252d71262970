#!/usr/bin/env python3
"""An ARM proxy without ARM hardware: count the aarch64 instructions that vpr
and OpenCV 4.10 execute for the same feature extraction, under one QEMU.

QEMU user emulation gives no timing, but its TCG plugins count executed guest
instructions: libinsn (total) and libhowvec (by instruction class). Both run
inline (a counter add per instruction, no callback). The QEMU comes from
tools/build_qemu_plugins.sh (Debian's qemu-user has no plugin support).

Sides, both single-threaded, on the same PNG files:
- vpr: the static aarch64 release binary of `scripts/cross-test.sh
  --build-only aarch64` (target/cross/dist/vpr-aarch64-unknown-linux-gnu),
  `vpr --threads 1 bench --detector D --repeat R IMAGES`.
- OpenCV: the opencv-python-headless 4.10.0.84 aarch64 wheel from PyPI (and
  numpy's), run by Debian bookworm's arm64 CPython 3.11 from a sysroot of
  arm64 packages (apt-get download + dpkg -x, cached in ~/.cache/vpr-qemu),
  cv2.setNumThreads(1), the default detector (cv2.ORB_create() and so on, the
  parameters vpr's defaults reproduce), `detectAndCompute(img, None)`.
- OpenCV for SURF, which the wheel lacks (nonfree): the static aarch64
  binary of tools/build_opencv_nonfree_aarch64.sh (OpenCV 4.10 and
  opencv_contrib cross-compiled with OPENCV_ENABLE_NONFREE, default aarch64
  baseline; tools/opencv_arm/opencv_count.cpp, the same loop as the Python
  script in C++, `cv::setNumThreads(1)`), when it is present
  (~/.cache/vpr-qemu/opencv-nonfree-aarch64/bin/opencv_count or --cv-cross
  BIN); else SURF's row gives vpr's figures only. `--cv-cross-all` measures
  every detector with it instead of the wheel: how far that build's
  compiler and flags (GCC 12, -O3) move OpenCV's count from the wheel's
  (GCC 10) on the detectors both have.

Each measurement is remembered in ~/.cache/vpr-qemu/insn-counts.json, keyed
by side, detector, the image files and (for vpr and the cross-built OpenCV)
the binary and VPR_FORCE_SCALAR, so a second run reprints without emulating again. QEMU
passes the environment to the guest, so VPR_FORCE_SCALAR=1 measures vpr's
portable loops against its default build on one binary.

Start-up is subtracted exactly: `vpr bench --repeat R` extracts every image
1 + 2R times (a warm-up, R timed runs, R batch runs), and the OpenCV script
does the same; the difference of the R = 2 and R = 1 runs is 2 extractions
per image with everything else (process start, Python and module imports,
PNG decoding, first-touch page faults) cancelled. The constant part of the
R = 1 run, N(1) - 3 E, is reported as the side's start-up cost (for the
cross-built OpenCV: process start and PNG decoding, no Python).

Reported per detector: instructions per extraction of the image set, vpr /
OpenCV, instructions per pixel, and the vector share: AdvSIMD vector data
processing plus the AdvSIMD structure loads and stores (LD1/ST1...) over all
instructions. LDR/STR/LDP of Q registers are counted by howvec among the
plain loads and stores, so the share is a lower bound for both sides.

Beside it, a per-image memory-traffic estimate: bytes each stage of vpr's
pipeline reads and writes (each buffer once per pass, from the image size and
the default parameters; see `traffic`), which the instruction count does not
show: cache misses, memory latency, and how a Cortex-A53 (in order, 2-wide)
differs from an A76 (out of order, 4-wide) at the same count.

With --profile, instead: where vpr's instructions go, per function. One
`vpr bench --repeat 1` run per detector under the libhotblocks plugin (every
translated block with its instruction and execution counts), each block's
instructions charged to the function of the unstripped binary's symbol table
(`nm`) that holds its first address; the TOP functions are printed with
their share of the run (start-up included, a few per cent at these sizes).
This is what picks the loops worth a NEON path. With --blocks NAME, also the
hottest translated blocks of the functions whose name contains NAME, each
disassembled: where the instructions go inside one function into which
LLVM inlined every loop (SIFT's descriptor, for one).

Usage: python3 tools/arm_insn_count.py [--detectors orb,brisk,akaze,sift,surf]
       [--vpr BIN] [--sides vpr,opencv] [--cv-cross BIN] [--cv-cross-all]
       [--jobs N] [--markdown]
       [--profile [--top N] [--blocks NAME]] [IMAGE ...]
       (default images: fixtures/images/aero1.png graf1.png)
"""
import bisect
import argparse
import concurrent.futures
import glob
import json
import math
import os
import re
import struct
import subprocess
import sys
import tempfile
import threading
import zipfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CACHE = os.environ.get("VPR_QEMU_CACHE", os.path.expanduser("~/.cache/vpr-qemu"))
TRIPLE = "aarch64-unknown-linux-gnu"
DEFAULT_IMAGES = ["aero1", "graf1"]
DETECTORS = ["orb", "brisk", "akaze", "sift", "surf"]
OPENCV = {"orb", "brisk", "akaze", "sift"}
CV_CROSS = os.path.join(CACHE, "opencv-nonfree-aarch64", "bin", "opencv_count")
# Debian bookworm arm64 packages for CPython 3.11 and the wheels' C++ runtime.
ARM64_DEBS = ["python3.11-minimal", "libpython3.11-minimal", "libpython3.11-stdlib", "libc6",
              "libexpat1", "zlib1g", "libffi8", "libssl3", "libbz2-1.0", "liblzma5",
              "libstdc++6", "libgcc-s1", "libcrypt1", "libuuid1"]
WHEELS = ["opencv-python-headless==4.10.0.84", "numpy==1.26.4"]
CACHE_LOCK = threading.Lock()
VECTOR_CLASSES = ("AdvSIMD vector", "AdvSimd ldstmult", "AdvSimd ldstmult++",
                  "AdvSimd ldst", "AdvSimd ldst++")

OPENCV_SCRIPT = r"""
import sys
import cv2
cv2.setNumThreads(1)
name, repeat, paths = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
images = [cv2.imread(p, cv2.IMREAD_GRAYSCALE) for p in paths]
if name != "none":
    det = {"orb": cv2.ORB_create, "sift": cv2.SIFT_create, "brisk": cv2.BRISK_create,
           "akaze": cv2.AKAZE_create}[name]()
    # As `vpr bench --repeat R`: per image a warm-up and R runs, then R batches.
    for img in images:
        for _ in range(1 + repeat):
            det.detectAndCompute(img, None)
    for _ in range(repeat):
        for img in images:
            det.detectAndCompute(img, None)
"""


def run(cmd, **kw):
    return subprocess.run(cmd, check=True, **kw)


def qemu_prefix():
    out = run(["bash", os.path.join(ROOT, "tools", "build_qemu_plugins.sh")],
              stdout=subprocess.PIPE, text=True).stdout.strip().splitlines()[-1]
    return out


def sysroot():
    """Debian's arm64 CPython 3.11 with the OpenCV and numpy wheels."""
    root = os.path.join(CACHE, "sysroot-arm64")
    site = os.path.join(root, "site")
    if os.path.exists(os.path.join(site, "cv2")) and os.path.exists(os.path.join(root, "usr/bin/python3.11")):
        return root
    debs = os.path.join(CACHE, "debs")
    wheels = os.path.join(CACHE, "wheels")
    os.makedirs(debs, exist_ok=True)
    os.makedirs(wheels, exist_ok=True)
    run(["apt-get", "download"] + [p + ":arm64" for p in ARM64_DEBS], cwd=debs)
    run([sys.executable, "-m", "pip", "download", "--platform", "manylinux2014_aarch64",
         "--python-version", "3.11", "--only-binary=:all:", "--no-deps", "-d", wheels] + WHEELS)
    for deb in glob.glob(os.path.join(debs, "*_arm64.deb")):
        run(["dpkg", "-x", deb, root])
    os.makedirs(site, exist_ok=True)
    for whl in glob.glob(os.path.join(wheels, "*aarch64*.whl")):
        with zipfile.ZipFile(whl) as z:
            z.extractall(site)
    return root


def png_size(path):
    with open(path, "rb") as f:
        head = f.read(24)
    if head[:8] != b"\x89PNG\r\n\x1a\n":
        sys.exit(f"{path}: not a PNG")
    return struct.unpack(">II", head[16:24])


def count(prefix, cmd, env=(), sysroot_dir=None):
    """Guest instructions of `cmd` under the plugin QEMU: (total, {class: n})."""
    with tempfile.NamedTemporaryFile(suffix=".log") as log:
        qemu = [os.path.join(prefix, "bin", "qemu-aarch64"),
                "-plugin", os.path.join(prefix, "plugins", "libinsn.so") + ",inline=on",
                "-plugin", os.path.join(prefix, "plugins", "libhowvec.so") + ",inline=on",
                "-d", "plugin", "-D", log.name]
        if sysroot_dir:
            qemu += ["-L", sysroot_dir]
        for e in env:
            qemu += ["-E", e]
        run(qemu + cmd, stdout=subprocess.DEVNULL)
        text = open(log.name, encoding="utf-8", errors="replace").read()
    total = re.findall(r"^insns: (\d+)", text, re.M)
    if len(total) != 1:
        sys.exit(f"no libinsn total in the plugin log of {cmd[:3]}: {text[:400]!r}")
    classes = {m.group(1).strip(): int(m.group(2))
               for m in re.finditer(r"^Class: (.+?)\s*\t\((\d+) hits\)", text, re.M)}
    return int(total[0]), classes


def vector_share(classes, total):
    return sum(classes.get(c, 0) for c in VECTOR_CLASSES) / total if total else 0.0


def cache_key(side, det, images, binary):
    """What a measurement depends on: the side ("vpr", "cv" for the wheel,
    "cv-cross" for the cross-built OpenCV), detector, image files, and for
    the two static binaries the binary and VPR_FORCE_SCALAR (QEMU passes the
    environment on)."""
    files = [(os.path.abspath(p), os.path.getsize(p), int(os.path.getmtime(p))) for p in images]
    if side in ("vpr", "cv-cross"):
        files.append((os.path.abspath(binary), os.path.getsize(binary), int(os.path.getmtime(binary))))
    return json.dumps([side, det, files, os.environ.get("VPR_FORCE_SCALAR", "")])


def measure_cached(prefix, side, det, images, binary, root):
    """[`measure`], remembered in the cache directory (emulation is slow).
    `binary`: vpr's for the vpr side, the driver's for "cv-cross"."""
    path = os.path.join(CACHE, "insn-counts.json")
    key = cache_key(side, det, images, binary)
    with CACHE_LOCK:
        known = json.load(open(path)) if os.path.exists(path) else {}
    if key in known:
        return known[key]
    res = measure(prefix, side, det, images, binary, root)
    with CACHE_LOCK:
        known = json.load(open(path)) if os.path.exists(path) else {}
        known[key] = res
        with open(path + ".tmp", "w") as f:
            json.dump(known, f, indent=1)
        os.replace(path + ".tmp", path)
    return res


def measure(prefix, side, det, images, binary, root):
    """Per-extraction-set instructions and vector share of one side."""
    runs = {}
    for repeat in (1, 2):
        if side == "vpr":
            runs[repeat] = count(prefix, [binary, "--threads", "1", "bench", "--detector", det,
                                          "--repeat", str(repeat)] + images)
        elif side == "cv-cross":
            runs[repeat] = count(prefix, [binary, det, str(repeat)] + images)
        else:
            runs[repeat] = count(
                prefix,
                [os.path.join(root, "usr/bin/python3.11"), "-c", OPENCV_SCRIPT, det, str(repeat)] + images,
                env=["PYTHONPATH=" + os.path.join(root, "site"), "OPENBLAS_NUM_THREADS=1"],
                sysroot_dir=root)
    (n1, c1), (n2, c2) = runs[1], runs[2]
    work = (n2 - n1) / 2
    dclass = {k: c2.get(k, 0) - c1.get(k, 0) for k in c2}
    return {"insns": work, "startup": n1 - 3 * work, "vector": vector_share(dclass, n2 - n1)}


def profile(prefix, det, images, vpr, top, blocks=None):
    """vpr's instructions per function for one detector: the total, the TOP
    [(share, insns, name)], and, for the functions whose name contains
    `blocks`, their TOP translated blocks [(share, insns, start address,
    length in instructions, name)] (the loops inside one inlined function)."""
    symbols = []
    nm = subprocess.run(["nm", "-n", "-C", "--defined-only", vpr], check=True,
                        stdout=subprocess.PIPE, text=True).stdout
    for line in nm.splitlines():
        parts = line.split(" ", 2)
        if len(parts) == 3 and parts[1] in "tTwW":
            symbols.append((int(parts[0], 16), parts[2]))
    if not symbols:
        sys.exit(f"{vpr} has no symbol table (pass the unstripped binary)")
    starts = [a for a, _ in symbols]
    with tempfile.NamedTemporaryFile(suffix=".log") as log:
        run([os.path.join(prefix, "bin", "qemu-aarch64"),
             "-plugin", os.path.join(prefix, "plugins", "libhotblocks.so") + ",inline=on",
             "-d", "plugin", "-D", log.name,
             vpr, "--threads", "1", "bench", "--detector", det, "--repeat", "1"] + images,
            stdout=subprocess.DEVNULL)
        text = open(log.name, encoding="utf-8", errors="replace").read()
    per_fn, per_block = {}, {}
    for m in re.finditer(r"^0x([0-9a-f]+), \d+, (\d+), (\d+)$", text, re.M):
        pc, insns, execs = int(m.group(1), 16), int(m.group(2)), int(m.group(3))
        i = bisect.bisect_right(starts, pc) - 1
        name = symbols[i][1] if i >= 0 else "?"
        per_fn[name] = per_fn.get(name, 0) + insns * execs
        if blocks and blocks in name:
            # One block can be translated more than once (per CPU, or after
            # a flush): its executions add up.
            n, _, _ = per_block.get(pc, (0, insns, name))
            per_block[pc] = (n + insns * execs, insns, name)
    total = sum(per_fn.values())
    if not total:
        sys.exit(f"no libhotblocks blocks in the plugin log: {text[:400]!r}")
    rows = sorted(((n / total, n, name) for name, n in per_fn.items()), reverse=True)
    hot = sorted(((n / total, n, pc, length, name) for pc, (n, length, name) in per_block.items()),
                 reverse=True)
    return total, rows[:top], hot[:top]


def disassemble(vpr, pc, length):
    """The block's instructions (aarch64 instructions are 4 bytes), from
    aarch64-linux-gnu-objdump when it is installed."""
    try:
        out = subprocess.run(["aarch64-linux-gnu-objdump", "-d", "--no-show-raw-insn",
                              f"--start-address={pc:#x}", f"--stop-address={pc + 4 * length:#x}", vpr],
                             check=True, stdout=subprocess.PIPE, text=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return []
    return [line.strip() for line in out.splitlines() if re.match(r"^\s+[0-9a-f]+:\t", line)]


def short(name, width=110):
    """A demangled Rust symbol without its hash and generic noise, for a table."""
    name = re.sub(r"::h[0-9a-f]{16}$", "", name)
    return name if len(name) <= width else name[:width - 1] + "…"


# ---------------------------------------------------------------- traffic

def traffic(det, w, h):
    """Estimated bytes read + written per stage of one extraction by vpr with
    the default parameters: every buffer of a pass counted once (perfect
    reuse inside a pass, none between passes), descriptors and per-keypoint
    work left out (small beside the image passes at these sizes). u8 images
    are 1 byte a pixel, f32 4; a separable blur reads, writes a row buffer,
    reads it and writes."""
    p = w * h
    stages = []
    if det == "orb":
        # 8 levels, scale 1.2: each level resized from the one before (read
        # levels 0-6, write 1-7), FAST on each (read), the 7x7 Gaussian of
        # each level for the descriptors (read + write).
        levels = sum(p / 1.2 ** (2 * i) for i in range(8))
        stages = [("pyramid (resize)", (levels - p / 1.2 ** 14) + (levels - p)), ("FAST + NMS", levels),
                  ("Gaussian 7x7", 2 * levels)]
    elif det == "brisk":
        # 4 octaves and 4 intra-octaves (1.5x down): each layer built from the
        # one before (read + write), AGAST 9-16 on each (read), scores on the
        # neighbours' layers (read 3); the descriptor's integral image (u32).
        layers = sum(p / 4 ** o * (1 + 1 / 2.25) for o in range(4))
        stages = [("scale space", 2 * layers), ("AGAST", layers), ("scores, NMS", 3 * layers),
                  ("integral image", p + 4 * p)]
    elif det == "sift":
        # Upsampled base (f32, 4 p pixels), 6 Gaussians (5 blurs) and 5 DoG per
        # octave, extrema over 3 DoG triples; octaves down to 8 px or so.
        octaves = int(round(math.log2(min(w, h)))) - 2 + 1
        px = sum(4 * p / 4 ** o for o in range(octaves))
        stages = [("upsample + base blur", p + 4 * p * 4 + 16 * 4 * p),
                  ("Gaussian pyramid", 5 * 16 * px), ("DoG", 5 * 12 * px),
                  ("extrema", 3 * 3 * 4 * px)]
    elif det == "akaze":
        # 4 octaves x 4 sublevels of f32 images; per level: the flow (Scharr of
        # a smoothed copy), FED steps (each reads Lt and the flow, writes Lt),
        # and the Hessian determinant (Lx, Ly, Lxx, Lxy, Lyy, det).
        times = [0.5 * (1.6 * 2 ** (o + s / 4)) ** 2 for o in range(4) for s in range(4)]
        stages_px = {"diffusivity": 0.0, "FED": 0.0, "Hessian": 0.0}
        for i, t in enumerate(times):
            lp = p / 4 ** (i // 4)
            if i == 0:
                continue
            n = math.ceil(math.sqrt(3 * (t - times[i - 1]) / 0.25 + 0.25) - 0.5 - 1e-8)
            stages_px["diffusivity"] += lp * (16 + 12 + 12)
            stages_px["FED"] += lp * 12 * n
        for i in range(len(times)):
            stages_px["Hessian"] += p / 4 ** (i // 4) * (4 + 8 + 8 + 12 + 12 + 4)
        stages = [("base image + blur", p + 4 * p + 16 * p)] + list(stages_px.items())
    elif det == "surf":
        # Integral image (u8 in, f64 out as OpenCV), 4 octaves x 4 layers of
        # box-filter responses sampled every 2^o pixels (8 integral reads per
        # sample from cache, a det and a trace sign written).
        stages = [("integral image", p + 8 * p)]
        stages.append(("Hessian layers", sum(4 * (p / 4 ** o) * (8 + 5) for o in range(4))))
        stages.append(("extrema", sum(2 * 3 * (p / 4 ** o) * 4 for o in range(4))))
    return stages


def human(n):
    return f"{n / 1e6:.1f} M" if n < 1e9 else f"{n / 1e9:.2f} G"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--detectors", default=",".join(DETECTORS))
    ap.add_argument("--vpr", default=os.path.join(ROOT, "target", "cross", "dist", "vpr-" + TRIPLE))
    ap.add_argument("--sides", default="vpr,opencv", help="vpr, opencv or both")
    ap.add_argument("--cv-cross", default=CV_CROSS, metavar="BIN",
                    help="the static OpenCV driver of tools/build_opencv_nonfree_aarch64.sh, "
                         "OpenCV's side for SURF (default: %(default)s)")
    ap.add_argument("--cv-cross-all", action="store_true",
                    help="measure every detector's OpenCV side with that driver, not the wheel")
    ap.add_argument("--jobs", type=int, default=4, help="QEMU runs at a time")
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--profile", action="store_true", help="vpr's instructions per function instead")
    ap.add_argument("--top", type=int, default=12, help="functions per detector with --profile")
    ap.add_argument("--blocks", metavar="NAME",
                    help="with --profile: also the TOP blocks of the functions whose name contains NAME, "
                         "disassembled (the loops of an inlined function)")
    ap.add_argument("images", nargs="*")
    args = ap.parse_args()
    images = args.images or [os.path.join(ROOT, "fixtures", "images", n + ".png") for n in DEFAULT_IMAGES]
    dets = args.detectors.split(",")
    if args.profile:
        prefix = qemu_prefix()
        with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
            jobs = {d: pool.submit(profile, prefix, d, images, args.vpr, args.top, args.blocks) for d in dets}
            for d in dets:
                total, rows, hot = jobs[d].result()
                print(f"{d}: {human(total)} instructions (`vpr bench --repeat 1`, "
                      f"{', '.join(os.path.basename(p) for p in images)}), by function:")
                for share, n, name in rows:
                    print(f"  {100 * share:5.1f}%  {human(n):>9}  {short(name)}")
                if args.blocks:
                    print(f"{d}: hottest blocks of the functions matching {args.blocks!r}:")
                for share, n, pc, length, name in hot:
                    print(f"  {100 * share:5.1f}%  {human(n):>9}  {pc:#x} ({length} insns)  {short(name, 60)}")
                    for line in disassemble(args.vpr, pc, length):
                        print(f"      {line}")
        return
    sides = set(args.sides.split(","))
    if "vpr" in sides and not os.path.exists(args.vpr):
        run(["bash", os.path.join(ROOT, "scripts", "cross-test.sh"), "--build-only", "aarch64"])
    prefix = qemu_prefix()
    # Which OpenCV measures each detector: the wheel, else the cross build.
    cross = os.path.exists(args.cv_cross)
    if args.cv_cross_all and not cross:
        sys.exit(f"{args.cv_cross} is missing: run tools/build_opencv_nonfree_aarch64.sh")
    cv_side = {d: "cv-cross" if cross and (args.cv_cross_all or d not in OPENCV) else "cv"
               for d in dets if d in OPENCV or cross}
    root = sysroot() if "opencv" in sides and "cv" in cv_side.values() else None
    sizes = [png_size(p) for p in images]
    pixels = sum(w * h for w, h in sizes)
    jobs = {}
    with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
        for d in dets:
            if "vpr" in sides:
                jobs[d, "vpr"] = pool.submit(measure_cached, prefix, "vpr", d, images, args.vpr, root)
            if d in cv_side and "opencv" in sides:
                jobs[d, "cv"] = pool.submit(measure_cached, prefix, cv_side[d], d, images,
                                            args.cv_cross if cv_side[d] == "cv-cross" else args.vpr, root)
        res = {k: f.result() for k, f in jobs.items()}
    names = ", ".join(f"{os.path.basename(p)} {w}x{h}" for p, (w, h) in zip(images, sizes))
    qemu_version = run([os.path.join(prefix, "bin", "qemu-aarch64"), "--version"],
                       stdout=subprocess.PIPE, text=True).stdout.splitlines()[0]
    print(f"aarch64 instructions per extraction of {names} ({pixels} pixels), one thread; {qemu_version}, "
          f"plugins libinsn + libhowvec (inline)")
    bar = "|" if args.markdown else " "
    head = ["detector", "vpr insns", "OpenCV insns", "vpr/OpenCV", "vpr insn/px", "OpenCV insn/px",
            "vpr vector", "OpenCV vector"]
    print(bar + bar.join(f" {h} " for h in head) + bar)
    if args.markdown:
        print("|" + "|".join("---" for _ in head) + "|")
    for d in dets:
        v, c = res.get((d, "vpr")), res.get((d, "cv"))
        row = [d, human(v["insns"]) if v else "n/a", human(c["insns"]) if c else "n/a",
               f"{v['insns'] / c['insns']:.2f}" if v and c else "n/a",
               f"{v['insns'] / pixels:.0f}" if v else "n/a", f"{c['insns'] / pixels:.0f}" if c else "n/a",
               f"{100 * v['vector']:.1f}%" if v else "n/a", f"{100 * c['vector']:.1f}%" if c else "n/a"]
        print(bar + bar.join(f" {x} " for x in row) + bar)
    if "opencv" in sides:
        wheel = [d for d in dets if cv_side.get(d) == "cv"]
        built = [d for d in dets if cv_side.get(d) == "cv-cross"]
        print("OpenCV side:" +
              (f" {', '.join(wheel)}: the opencv-python-headless 4.10.0.84 aarch64 wheel;" if wheel else "") +
              (f" {', '.join(built)}: the cross build {args.cv_cross} "
               "(tools/build_opencv_nonfree_aarch64.sh);" if built else "") +
              "".join(f" {d}: none;" for d in dets if d not in cv_side))
    su = {side: [r["startup"] for (d, s), r in res.items()
                 if (s == "vpr" and side == "vpr") or (s == "cv" and cv_side[d] == side)]
          for side in ("vpr", "cv", "cv-cross")}
    print("start-up and decoding (subtracted):" +
          (" vpr " + human(sum(su["vpr"]) / len(su["vpr"])) if su["vpr"] else "") +
          (" OpenCV wheel (Python, numpy, cv2 imports) " + human(sum(su["cv"]) / len(su["cv"]))
           if su["cv"] else "") +
          (" OpenCV cross build (process start, decoding) " + human(sum(su["cv-cross"]) / len(su["cv-cross"]))
           if su["cv-cross"] else ""))
    print()
    print(f"estimated memory traffic of one vpr extraction (bytes read + written per stage), {names}:")
    for d in dets:
        parts = [(s, sum(b for p, (w, h) in zip(images, sizes) for st, b in traffic(d, w, h) if st == s))
                 for s, _ in traffic(d, *sizes[0])]
        total = sum(b for _, b in parts)
        per_px = total / pixels
        print(f"  {d}: {total / 2**20:.1f} MiB ({per_px:.0f} B/px): " +
              ", ".join(f"{s} {b / 2**20:.1f} MiB" for s, b in parts))


if __name__ == "__main__":
    main()
