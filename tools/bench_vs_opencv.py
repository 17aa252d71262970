#!/usr/bin/env python3
"""Time feature extraction: OpenCV's detectAndCompute vs `vpr bench`, for ORB
(cv2.ORB_create(), the default), SIFT (cv2.SIFT_create(), `--detector sift`),
BRISK (cv2.BRISK_create(), `--detector brisk`), AKAZE (cv2.AKAZE_create(),
`--detector akaze`) or SURF (cv2.xfeatures2d.SURF_create(), `--detector surf`,
which needs the nonfree build of tools/build_opencv_nonfree.sh: run this script as
`PYTHONPATH=/opt/opencv-nonfree/python LD_LIBRARY_PATH=/opt/opencv-nonfree/install/lib /usr/bin/python3`).

Both sides see the same gray images in the same run. OpenCV runs single-
threaded (cv2.setNumThreads(1)) in its default optimised mode
(cv2.setUseOptimized(True): AVX2 / IPP dispatch on); vpr runs with
`--threads 1`. Each side reports the median of --repeat timed runs per image
(decoding excluded, one warm-up run first); the whole comparison is repeated
--rounds times, alternating sides, and the smallest median per image and side
is kept, which damps the noise of a shared machine.

By default (`--set fixtures`) the images are the photographs of
fixtures/images/ resized to 640x480 (cv2.INTER_AREA), written to a temporary
directory as PNG.

`--set broad` is the broad set of issue 16: the BROAD photographs of the
opencv-doc package's sample data (none of them a fixture), each resized with
cv2.INTER_AREA to its size from BROAD_SIZES (320x240 to 1280x960, assigned
in turn), written as PNG to target/bench-broad/ (regenerated on every run,
never committed; the source directory is --broad-src, by default
/work/opencv-doc/usr/share/doc/opencv-doc/examples/data, which
`apt-get download opencv-doc && dpkg -x opencv-doc*.deb DIR` provides).
In this mode every image is timed by both sides back to back (OpenCV
--repeat runs, then `vpr bench` on that image alone) in each of --rounds
rounds; the figure per image and side is the median over rounds of the
per-round medians. `--threads N` runs both sides with N threads
(cv2.setNumThreads(N), `vpr --threads N`) on one image at a time: the
single-image latency of issue 16. `--vpr-base BIN` times a second vpr
binary in the same loop (before/after tables). The header names the host CPU, its SIMD
level (from /proc/cpuinfo flags) and the load average.

`--set skimage` is the second, independent set of issue 29: the SKIMAGE
photographs bundled in scikit-image's wheel (skimage/data/, version
SKIMAGE_VERSION: other scenes, other cameras, no opencv-doc image), at their
own sizes (172x448 text to 1411x1411 retina) and from flat (moon, text,
page, clock_motion) to dense texture (grass, gravel, brick,
hubble_deep_field). The wheel is read as a zip (scikit-image is not
installed or imported): --skimage-wheel FILE, else the one `pip download
scikit-image==SKIMAGE_VERSION --no-deps` puts in ~/.cache/vpr/skimage/ on
the first run. Each image is decoded by cv2.imdecode(IMREAD_GRAYSCALE) and
written as PNG to target/bench-skimage/ (never committed); then it is timed
as the broad set is.

Prints per image: OpenCV ms, vpr ms, ratio vpr/OpenCV (of the medians, and
of the minima, which other load on a shared machine disturbs least); then the
median ratios,
and the batch speed-up of `vpr --threads 2` over `--threads 1` on all images
(the images are extracted in parallel across the pool).

Usage: python3 tools/bench_vs_opencv.py [--detector orb|sift|brisk|akaze|surf] [--vpr target/release/vpr] [--repeat 15]
       [--rounds 3] [--markdown] [--set fixtures|broad|skimage] [--skimage-wheel WHL] [--threads N] [IMAGE ...]
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import cv2

PHOTOS = ["aero1", "aero3", "graf1", "graf3", "box", "box_in_scene", "building",
          "basketball1", "baboon", "leuvenA"]

# The broad set: opencv-doc sample photographs that are not fixtures, and the
# size each is resized to (BROAD_SIZES in turn, so every size has 4 images).
BROAD = ["Blender_Suzanne1.jpg", "HappyFish.jpg", "LinuxLogo.jpg", "aloeL.jpg",
         "apple.jpg", "basketball2.png", "blox.jpg", "board.jpg",
         "butterfly.jpg", "cards.png", "chicky_512.png", "detect_blob.png",
         "ela_original.jpg", "fruits.jpg", "home.jpg", "left01.jpg",
         "leuvenB.jpg", "licenseplate_motion.jpg", "messi5.jpg", "orange.jpg",
         "pca_test1.jpg", "rubberwhale1.png", "starry_night.jpg", "sudoku.png"]
BROAD_SIZES = [(320, 240), (480, 360), (640, 480), (800, 600), (1024, 768), (1280, 960)]
BROAD_SRC = "/work/opencv-doc/usr/share/doc/opencv-doc/examples/data"

# The second set: every photograph (not the drawings, charts and synthetic
# phantoms) in scikit-image's wheel, at its own size.
SKIMAGE = ["astronaut.png", "brick.png", "camera.png", "cell.png", "chelsea.png",
           "clock_motion.png", "coffee.png", "coins.png", "grass.png", "gravel.png",
           "hubble_deep_field.jpg", "ihc.png", "moon.png", "motorcycle_left.png",
           "motorcycle_right.png", "page.png", "retina.jpg", "rocket.jpg", "text.png"]
SKIMAGE_VERSION = "0.26.0"
SKIMAGE_CACHE = os.path.join(os.path.expanduser("~"), ".cache", "vpr", "skimage")


def broad_set(src, out_dir):
    """Writes the broad set into out_dir; returns the paths in BROAD order."""
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    for i, name in enumerate(BROAD):
        img = cv2.imread(os.path.join(src, name), cv2.IMREAD_GRAYSCALE)
        if img is None:
            sys.exit(f"{src}/{name}: cannot read (see --broad-src)")
        w, h = BROAD_SIZES[i % len(BROAD_SIZES)]
        p = os.path.join(out_dir, f"{os.path.splitext(name)[0]}_{w}x{h}.png")
        cv2.imwrite(p, cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA))
        paths.append(p)
    return paths


def skimage_wheel():
    """The cached scikit-image wheel, downloaded by pip on the first run."""
    def cached():
        return sorted(f for f in os.listdir(SKIMAGE_CACHE)
                      if f.startswith(f"scikit_image-{SKIMAGE_VERSION}-") and f.endswith(".whl"))
    os.makedirs(SKIMAGE_CACHE, exist_ok=True)
    if not cached():
        subprocess.run([sys.executable, "-m", "pip", "download", f"scikit-image=={SKIMAGE_VERSION}",
                        "--no-deps", "--only-binary", ":all:", "-d", SKIMAGE_CACHE], check=True)
    found = cached()
    if not found:
        sys.exit(f"no scikit-image {SKIMAGE_VERSION} wheel in {SKIMAGE_CACHE} (see --skimage-wheel)")
    return os.path.join(SKIMAGE_CACHE, found[0])


def skimage_set(wheel, out_dir):
    """Writes the scikit-image set into out_dir; returns the paths in SKIMAGE order."""
    import zipfile

    import numpy as np
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    with zipfile.ZipFile(wheel) as z:
        for name in SKIMAGE:
            img = cv2.imdecode(np.frombuffer(z.read(f"skimage/data/{name}"), np.uint8),
                               cv2.IMREAD_GRAYSCALE)
            if img is None:
                sys.exit(f"{wheel}: skimage/data/{name}: cannot decode")
            h, w = img.shape
            p = os.path.join(out_dir, f"{os.path.splitext(name)[0]}_{w}x{h}.png")
            cv2.imwrite(p, img)
            paths.append(p)
    return paths


def host_line():
    """CPU model, SIMD level and load average, for the header of every table."""
    model, flags = "unknown CPU", set()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                k, _, v = line.partition(":")
                if k.strip() == "model name" and model == "unknown CPU":
                    model = v.strip()
                elif k.strip() in ("flags", "Features") and not flags:
                    flags = set(v.split())
    except OSError:
        pass
    if "avx512f" in flags:
        simd = "AVX-512 (" + " ".join(sorted(f[6:].strip("_") for f in flags if f.startswith("avx512"))) + ")"
    elif "avx2" in flags:
        simd = "AVX2"
    elif "asimd" in flags or "neon" in flags:
        simd = "NEON"
    else:
        simd = "neither AVX2 nor AVX-512"
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    return f"host: {model}, {os.cpu_count()} CPUs, SIMD {simd}; load average {load}"


# OpenCV constructors with default parameters, by vpr registry name.
def _surf():
    if not hasattr(cv2, "xfeatures2d"):
        sys.exit("--detector surf needs OpenCV with the nonfree contrib modules: build it with "
                 "tools/build_opencv_nonfree.sh and run this script with the PYTHONPATH and "
                 "LD_LIBRARY_PATH it prints")
    return cv2.xfeatures2d.SURF_create()


CREATE = {"orb": lambda: cv2.ORB_create(), "sift": lambda: cv2.SIFT_create(),
          "brisk": lambda: cv2.BRISK_create(), "akaze": lambda: cv2.AKAZE_create(), "surf": _surf}


def opencv_times(paths, repeat, detector="orb", threads=1):
    cv2.setNumThreads(threads)
    cv2.setUseOptimized(True)
    det = CREATE[detector]()
    out = {}
    for p in paths:
        img = cv2.imread(p, cv2.IMREAD_GRAYSCALE)
        if img is None:
            sys.exit(f"{p}: cannot read image")
        det.detectAndCompute(img, None)
        times = []
        for _ in range(repeat):
            t = time.perf_counter()
            det.detectAndCompute(img, None)
            times.append((time.perf_counter() - t) * 1e3)
        out[p] = (statistics.median(times), min(times))
    return out


def vpr_report(vpr, paths, repeat, threads, detector="orb"):
    cmd = [vpr, "--threads", str(threads), "bench", "--detector", detector,
           "--repeat", str(repeat), "--json", *paths]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{res.stderr}")
    return json.loads(res.stdout)


def _spin(n):
    s = 0
    for i in range(n):
        s += i
    return s


def host_parallelism(n=3_000_000):
    """Throughput of two independent busy processes relative to one: about 2
    on an idle 2-core host, lower when other work saturates the cores. It
    tells how to read the --threads 2 figure."""
    import multiprocessing as mp
    t = time.perf_counter()
    _spin(n)
    one = time.perf_counter() - t
    procs = [mp.Process(target=_spin, args=(n,)) for _ in range(2)]
    t = time.perf_counter()
    for p in procs:
        p.start()
    for p in procs:
        p.join()
    two = time.perf_counter() - t
    return 2 * one / two


def broad_main(args, paths):
    """Per-image back-to-back timing (see the module doc)."""
    med_cv = {p: [] for p in paths}
    med_rs = {p: [] for p in paths}
    med_base = {p: [] for p in paths}
    min_cv = {p: float("inf") for p in paths}
    min_rs = {p: float("inf") for p in paths}
    kps, cv_kps, size = {}, {}, {}
    for _ in range(args.rounds):
        for p in paths:
            c_med, c_min = opencv_times([p], args.repeat, args.detector, args.threads)[p]
            med_cv[p].append(c_med)
            min_cv[p] = min(min_cv[p], c_min)
            im = vpr_report(args.vpr, [p], args.repeat, args.threads, args.detector)["images"][0]
            med_rs[p].append(im["median_ms"])
            min_rs[p] = min(min_rs[p], im["min_ms"])
            if args.vpr_base:
                imb = vpr_report(args.vpr_base, [p], args.repeat, args.threads, args.detector)["images"][0]
                med_base[p].append(imb["median_ms"])
            kps[p] = im["keypoints"]
            size[p] = f"{im['width']}x{im['height']}"
    det = CREATE[args.detector]()
    for p in paths:
        cv_kps[p] = len(det.detect(cv2.imread(p, cv2.IMREAD_GRAYSCALE), None))
    rows = []
    for p in paths:
        c, s = statistics.median(med_cv[p]), statistics.median(med_rs[p])
        b = statistics.median(med_base[p]) if args.vpr_base else float("nan")
        rows.append((os.path.basename(p), size[p], kps[p], cv_kps[p], c, b, b / c, s, s / c))
    ratios = [r[-1] for r in rows]
    med = statistics.median(ratios)
    worst = max(rows, key=lambda r: r[-1])
    slower = sum(r > 1.0 for r in ratios)
    print(host_line())
    print(f"detector {args.detector}, threads {args.threads} (both sides), {args.rounds} rounds x "
          f"{args.repeat} runs, median of per-round medians; OpenCV {cv2.__version__}, "
          f"useOptimized={cv2.useOptimized()}, getNumThreads={cv2.getNumThreads()}")
    base = ""
    if args.vpr_base:
        bratios = [r[6] for r in rows]
        bworst = max(rows, key=lambda r: r[6])
        base = (f"; before ({args.vpr_base}): median {statistics.median(bratios):.2f}, worst {bworst[0]} "
                f"{bworst[6]:.2f}, {sum(r > 1.0 for r in bratios)} slower")
    if args.markdown:
        print()
        if args.vpr_base:
            print("| image | size | keypoints (vpr / OpenCV) | OpenCV ms | vpr before ms | ratio before "
                  "| vpr ms | ratio |")
            print("|---|---|---:|---:|---:|---:|---:|---:|")
        else:
            print("| image | size | keypoints (vpr / OpenCV) | OpenCV ms | vpr ms | ratio |")
            print("|---|---|---:|---:|---:|---:|")
        for name, sz, k, ck, c, b, rb, s, r in rows:
            before = f" {b:.2f} | {rb:.2f} |" if args.vpr_base else ""
            print(f"| {name} | {sz} | {k} / {ck} | {c:.2f} |{before} {s:.2f} | {r:.2f} |")
        if args.vpr_base:
            print(f"| **median** | | | | | **{statistics.median(bratios):.2f}** | | **{med:.2f}** |")
        else:
            print(f"| **median** | | | | | **{med:.2f}** |")
        print()
    else:
        print(f"{'image':<36} {'size':>9} {'kps':>11} {'OpenCV ms':>10} {'before ms':>10} {'vpr ms':>10} "
              f"{'ratio':>7}")
        for name, sz, k, ck, c, b, rb, s, r in rows:
            print(f"{name:<36} {sz:>9} {f'{k}/{ck}':>11} {c:>10.2f} {b:>10.2f} {s:>10.2f} {r:>7.2f}")
    mins = {p: min_rs[p] / min_cv[p] for p in paths}
    wmin = max(mins, key=mins.get)
    print(f"median ratio vpr/OpenCV {med:.2f}; worst {worst[0]} {worst[-1]:.2f}; "
          f"{slower} of {len(rows)} images slower than OpenCV{base}")
    print(f"ratio of minima (least disturbed by other load): median {statistics.median(mins.values()):.2f}, "
          f"worst {os.path.basename(wmin)} {mins[wmin]:.2f}, {sum(v > 1.0 for v in mins.values())} slower")
    print(f"after: {host_line()}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--vpr", default=os.path.join(os.path.dirname(__file__), "..", "target", "release", "vpr"))
    ap.add_argument("--detector", choices=sorted(CREATE), default="orb")
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--markdown", action="store_true", help="print Markdown tables")
    ap.add_argument("--set", choices=["fixtures", "broad", "skimage"], default="fixtures",
                    help="image set when no IMAGE is given (see the module doc)")
    ap.add_argument("--broad-src", default=BROAD_SRC, help="opencv-doc sample data directory")
    ap.add_argument("--skimage-wheel", help="scikit-image wheel for --set skimage "
                    "(default: downloaded once into ~/.cache/vpr/skimage/)")
    ap.add_argument("--threads", type=int, default=1,
                    help="threads of both sides per image (broad and skimage modes only)")
    ap.add_argument("--vpr-base", help="a second vpr binary (e.g. a build of the previous commit), "
                    "timed in the same interleaved loop (broad and skimage modes only)")
    ap.add_argument("images", nargs="*")
    args = ap.parse_args()
    if args.set == "broad" and not args.images:
        out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "target", "bench-broad")
        broad_main(args, broad_set(args.broad_src, out))
        return
    if args.set == "skimage" and not args.images:
        out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "target", "bench-skimage")
        broad_main(args, skimage_set(args.skimage_wheel or skimage_wheel(), out))
        return

    tmp = None
    paths = args.images
    if not paths:
        tmp = tempfile.TemporaryDirectory()
        root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "fixtures", "images")
        for name in PHOTOS:
            img = cv2.imread(os.path.join(root, name + ".png"), cv2.IMREAD_GRAYSCALE)
            if img is None:
                sys.exit(f"missing fixture image {name}.png")
            small = cv2.resize(img, (640, 480), interpolation=cv2.INTER_AREA)
            p = os.path.join(tmp.name, name + "_640x480.png")
            cv2.imwrite(p, small)
            paths.append(p)

    best_cv = {p: float("inf") for p in paths}
    best_rs = {p: float("inf") for p in paths}
    min_cv = {p: float("inf") for p in paths}
    min_rs = {p: float("inf") for p in paths}
    kps = {}
    for _ in range(args.rounds):
        for p, (med_ms, min_ms) in opencv_times(paths, args.repeat, args.detector).items():
            best_cv[p] = min(best_cv[p], med_ms)
            min_cv[p] = min(min_cv[p], min_ms)
        rep = vpr_report(args.vpr, paths, args.repeat, 1, args.detector)
        for im in rep["images"]:
            best_rs[im["path"]] = min(best_rs[im["path"]], im["median_ms"])
            min_rs[im["path"]] = min(min_rs[im["path"]], im["min_ms"])
            kps[im["path"]] = im["keypoints"]

    ratios = []
    min_ratios = []
    rows = []
    for p in paths:
        r = best_rs[p] / best_cv[p]
        rm = min_rs[p] / min_cv[p]
        ratios.append(r)
        min_ratios.append(rm)
        rows.append((os.path.basename(p), kps[p], best_cv[p], best_rs[p], r, min_cv[p], min_rs[p], rm))
    med = statistics.median(ratios)
    med_min = statistics.median(min_ratios)

    batch1 = min(vpr_report(args.vpr, paths, args.repeat, 1, args.detector)["batch_ms"] for _ in range(args.rounds))
    batch2 = min(vpr_report(args.vpr, paths, args.repeat, 2, args.detector)["batch_ms"] for _ in range(args.rounds))
    control = host_parallelism()

    if args.markdown:
        print("| image | keypoints | OpenCV median ms | vpr median ms | ratio | OpenCV min ms | vpr min ms | ratio of mins |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|")
        for name, k, c, s, r, cm, sm, rm in rows:
            print(f"| {name} | {k} | {c:.3f} | {s:.3f} | {r:.2f} | {cm:.3f} | {sm:.3f} | {rm:.2f} |")
        print(f"| **median** | | | | **{med:.2f}** | | | **{med_min:.2f}** |")
        print()
        print(f"Batch of {len(paths)} images: `--threads 1` {batch1:.1f} ms, "
              f"`--threads 2` {batch2:.1f} ms, speed-up {batch1 / batch2:.2f}x "
              f"(host control: two independent busy processes run at {control:.2f}x the throughput of one).")
    else:
        print(f"{'image':<28} {'kps':>5} {'OpenCV ms':>10} {'vpr ms':>10} {'ratio':>7} {'min ratio':>10}")
        for name, k, c, s, r, cm, sm, rm in rows:
            print(f"{name:<28} {k:>5} {c:>10.3f} {s:>10.3f} {r:>7.2f} {rm:>10.2f}")
        print(f"median ratio vpr/OpenCV: {med:.2f} (of medians), {med_min:.2f} (of minima)")
        print(f"batch of {len(paths)} images: threads=1 {batch1:.1f} ms, threads=2 {batch2:.1f} ms, "
              f"speed-up {batch1 / batch2:.2f}x (host control: 2 busy processes = {control:.2f}x one)")
    print(f"OpenCV {cv2.__version__}, cv2.useOptimized()={cv2.useOptimized()}, "
          f"cv2.getNumThreads()={cv2.getNumThreads()}")
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
