#!/usr/bin/env python3
"""Is the cross-built aarch64 OpenCV a fair SURF reference? Compares its SURF
output, run under qemu-aarch64, with the x86_64 nonfree build's (the one
tools/build_opencv_nonfree.sh installs and tools/opencv_reference.py uses for
the committed SURF fixtures): keypoint count, every keypoint field and every
descriptor value, exactly, and where they differ, by how much.

aarch64 side: `opencv_count --dump surf 0 IMAGES` (tools/opencv_arm/
opencv_count.cpp, built by tools/build_opencv_nonfree_aarch64.sh). x86_64
side: cv2.xfeatures2d.SURF_create() with the defaults, cv2.setNumThreads(1),
detectAndCompute on the same grayscale images, in /usr/bin/python3 with the
nonfree build on PYTHONPATH / LD_LIBRARY_PATH (set here).

Usage: python3 tools/opencv_arm/check_surf.py [--driver BIN] [--opencv PREFIX]
       [--detector surf] [IMAGE ...]   (default images: fixtures/images/aero1.png graf1.png)
Exit status 0 when both builds agree exactly, 1 otherwise.
"""
import argparse
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CACHE = os.environ.get("VPR_QEMU_CACHE", os.path.expanduser("~/.cache/vpr-qemu"))

X86_SCRIPT = r"""
import sys
import cv2
cv2.setNumThreads(1)
name, paths = sys.argv[1], sys.argv[2:]
det = {"surf": lambda: cv2.xfeatures2d.SURF_create(), "sift": cv2.SIFT_create, "orb": cv2.ORB_create,
       "brisk": cv2.BRISK_create, "akaze": cv2.AKAZE_create}[name]()
for p in paths:
    kps, desc = det.detectAndCompute(cv2.imread(p, cv2.IMREAD_GRAYSCALE), None)
    print(p, "keypoints", len(kps))
    for i, k in enumerate(kps):
        print("kp", *(float(v).hex() for v in (k.pt[0], k.pt[1], k.size, k.angle, k.response)),
              k.octave, k.class_id)
        print("d", *(float(v).hex() if desc.dtype.kind == "f" else int(v) for v in desc[i]))
"""


def parse(text):
    """{image: [(keypoint fields, descriptor values)]} from a --dump listing."""
    out, cur = {}, None
    for line in text.splitlines():
        parts = line.split()
        if len(parts) >= 3 and parts[1] == "keypoints":
            cur = out.setdefault(parts[0], [])
        elif parts and parts[0] == "kp":
            kp = tuple(float.fromhex(v) for v in parts[1:6]) + tuple(int(v) for v in parts[6:8])
            cur.append([kp, None])
        elif parts and parts[0] == "d":
            cur[-1][1] = tuple(float.fromhex(v) if "x" in v else float(v) for v in parts[1:])
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--driver", default=os.path.join(CACHE, "opencv-nonfree-aarch64", "bin", "opencv_count"))
    ap.add_argument("--opencv", default="/opt/opencv-nonfree", help="the x86_64 nonfree build's PREFIX")
    ap.add_argument("--detector", default="surf")
    ap.add_argument("--qemu", default="qemu-aarch64")
    ap.add_argument("images", nargs="*")
    args = ap.parse_args()
    images = [os.path.abspath(p) for p in args.images] or [
        os.path.join(ROOT, "fixtures", "images", n + ".png") for n in ("aero1", "graf1")]
    if not os.path.exists(args.driver):
        sys.exit(f"{args.driver} is missing: run tools/build_opencv_nonfree_aarch64.sh")
    arm = subprocess.run([args.qemu, args.driver, "--dump", args.detector, "0"] + images,
                         check=True, stdout=subprocess.PIPE, text=True).stdout
    env = dict(os.environ, PYTHONPATH=os.path.join(args.opencv, "python"),
               LD_LIBRARY_PATH=os.path.join(args.opencv, "install", "lib"))
    x86 = subprocess.run(["/usr/bin/python3", "-c", X86_SCRIPT, args.detector] + images,
                         check=True, stdout=subprocess.PIPE, text=True, env=env).stdout
    a, b = parse(arm), parse(x86)
    same = True
    for p in images:
        ka, kb = a.get(p, []), b.get(p, [])
        n = min(len(ka), len(kb))
        kp_diff = sum(ka[i][0] != kb[i][0] for i in range(n))
        d_diff = sum(x != y for i in range(n) for x, y in zip(ka[i][1], kb[i][1]))
        d_max = max((abs(x - y) for i in range(n) for x, y in zip(ka[i][1], kb[i][1])), default=0.0)
        values = sum(len(ka[i][1]) for i in range(n))
        fields = ("x", "y", "size", "angle", "response", "octave", "class_id")
        kp_max = {f: max((abs(ka[i][0][j] - kb[i][0][j]) for i in range(n)), default=0.0)
                  for j, f in enumerate(fields)}
        ok = len(ka) == len(kb) and kp_diff == 0 and d_diff == 0
        same &= ok
        print(f"{os.path.basename(p)}: {args.detector} keypoints aarch64 {len(ka)} x86_64 {len(kb)}; "
              f"keypoints differing {kp_diff}/{n}; descriptor values differing {d_diff}/{values} "
              f"(max |diff| {d_max:.3g}): {'identical' if ok else 'DIFFERENT'}; max |diff| per keypoint field: "
              + ", ".join(f"{f} {v:.3g}" for f, v in kp_max.items()))
    sys.exit(0 if same else 1)


if __name__ == "__main__":
    main()
