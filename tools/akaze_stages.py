#!/usr/bin/env python3
"""Write AKAZE's intermediate values for the stage tests (tests/akaze_stages.rs).

Usage:
    python3 tools/akaze_stages.py [--images DIR] [--out DIR] [--only aero1,box]

For each fixture image this writes fixtures/opencv/akaze_stages/<image>.json.gz:

- "levels": per evolution level its width, height, esigma, sigma_size,
  octave and border (float32 values as bit patterns, "esigma_bits");
- "kcontrast_bits": the contrast factor of the image;
- "fed": the FED step sizes of every level after the first, as float32 bits;
- "lt", "ldet": per level, the CRC-32 of the evolution image Lt and of the
  response Ldet (little-endian float32 bytes, row-major), their sum in
  double and their largest absolute value.

OpenCV exposes none of these through its Python API, so the script rebuilds
AKAZE's scale space the way kaze/AKAZEFeatures.cpp does, calling cv2 for
every OpenCV primitive it uses (GaussianBlur, Scharr, resize INTER_AREA,
sepFilter2D) on the portable path (setUseOptimized(False), one thread), and
numpy float32 element-wise arithmetic (IEEE, no fused multiply-add) for the
code written inline in AKAZEFeatures.cpp: compute_kcontrast, pm_g2, the
diffusion stencil nld_step_scalar_one_lane, the determinant. The FED step
sizes follow fed.cpp with float32 arithmetic and the C library's cosf (as
OpenCV calls it). The keypoints this rebuilt scale space gives are checked
against cv2.AKAZE_create() on the same image, so the rebuild is verified
wherever its output is observable.

The default parameters only (PM_G2, 4 octaves, 4 layers).
"""
import argparse
import ctypes
import gzip
import io
import json
import math
import os
import zlib

import cv2
import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
F = np.float32
LIBM = ctypes.CDLL("libm.so.6")
LIBM.cosf.restype = ctypes.c_float
LIBM.cosf.argtypes = [ctypes.c_float]
LIBM.powf.restype = ctypes.c_float
LIBM.powf.argtypes = [ctypes.c_float, ctypes.c_float]

OCTAVES, LAYERS = 4, 4
SOFFSET = F(1.6)
DERIVATIVE_FACTOR = F(1.5)


def bits(v):
    return int(np.array([v], dtype=np.float32).view(np.uint32)[0])


def cv_round(v):
    return int(np.rint(v))


def level_specs(w, h):
    specs = []
    smax = F(10.0) * F(math.sqrt(2.0))
    for i in range(OCTAVES):
        power = 1 << i
        rfactor = F(1.0) / F(power)
        lh, lw = int(F(h) * rfactor), int(F(w) * rfactor)
        if (lw < 80 or lh < 40) and i != 0:
            break
        for j in range(LAYERS):
            e = F(F(j) / F(LAYERS) + F(i))
            esigma = F(SOFFSET * F(LIBM.powf(2.0, float(e))))
            sigma_size = cv_round(F(esigma * DERIVATIVE_FACTOR) / F(power))
            specs.append(dict(width=lw, height=lh, esigma=esigma, sigma_size=sigma_size,
                              octave=i, etime=F(F(0.5) * F(esigma * esigma)),
                              border=cv_round(F(smax * F(sigma_size))) + 1))
    return specs


def is_prime(n):
    if n <= 1:
        return False
    if n in (2, 3, 5, 7):
        return True
    if n % 2 == 0 or n % 3 == 0 or n % 5 == 0 or n % 7 == 0:
        return False
    upper = int(F(math.sqrt(F(1.0) + F(n))))
    d = 11
    while d <= upper:
        if n % d == 0:
            return False
        d += 2
    return True


def fed_tau(t, tau_max=F(0.25)):
    t = F(t)
    n = math.ceil(F(F(F(math.sqrt(F(F(F(3.0) * t) / tau_max) + F(0.25))) - F(0.5)) - F(1.0e-8)))
    if n <= 0:
        return []
    scale = F(F(F(3.0) * t) / F(tau_max * F(n * (n + 1))))
    c = F(F(1.0) / F(F(4.0) * F(n) + F(2.0)))
    d = F(F(scale * tau_max) / F(2.0))
    tauh = []
    for k in range(n):
        h = F(LIBM.cosf(float(F(F(F(math.pi) * F(F(2.0) * F(k) + F(1.0))) * c))))
        tauh.append(F(d / F(h * h)))
    kappa, prime = n // 2, n + 1
    while not is_prime(prime):
        prime += 1
    tau, k, l = [], 0, 0
    while l < n:
        index = ((k + 1) * kappa) % prime - 1
        while index >= n:
            k += 1
            index = ((k + 1) * kappa) % prime - 1
        tau.append(tauh[index])
        k += 1
        l += 1
    return tau


def kcontrast(lx, ly, perc=F(0.7), nbins=300):
    gx, gy = lx[1:-1, 1:-1], ly[1:-1, 1:-1]
    modg = np.sqrt(gx * gx + gy * gy).astype(np.float32)
    hmax = F(modg.max()) if modg.size else F(0)
    if hmax == 0:
        return F(0.03)
    scaled = (modg * F(F(nbins - 1) / hmax)).astype(np.float32)
    hist = np.bincount(scaled.astype(np.int64).ravel(), minlength=nbins)
    nthreshold = int(F(F(modg.size - hist[0]) * perc))
    nelements = 0
    for k in range(1, nbins):
        if nelements >= nthreshold:
            return F(F(hmax * F(k)) / F(nbins))
        nelements += int(hist[k])
    return F(0.03)


def nld_step(lt, lf, step):
    """nld_step_scalar_one_lane: right, left, below, above, in that order."""
    h, w = lt.shape
    out = np.zeros_like(lt)

    def flux(fc, fn, tc, tn):
        return (fc + fn) * (tn - tc)

    c, f = lt[1:-1, 1:-1], lf[1:-1, 1:-1]
    s = flux(f, lf[1:-1, 2:], c, lt[1:-1, 2:]) + flux(f, lf[1:-1, :-2], c, lt[1:-1, :-2])
    s = s + flux(f, lf[2:, 1:-1], c, lt[2:, 1:-1])
    s = s + flux(f, lf[:-2, 1:-1], c, lt[:-2, 1:-1])
    out[1:-1, 1:-1] = s * step
    # First column: right, below, above. Last column: left, below, above.
    for col, side in ((0, 1), (w - 1, w - 2)):
        c, f = lt[1:-1, col], lf[1:-1, col]
        s = flux(f, lf[1:-1, side], c, lt[1:-1, side]) + flux(f, lf[2:, col], c, lt[2:, col])
        s = s + flux(f, lf[:-2, col], c, lt[:-2, col])
        out[1:-1, col] = s * step
    # First row: right, left, below. Last row: right, left, above. Corners 0.
    for row, other in ((0, 1), (h - 1, h - 2)):
        c, f = lt[row, 1:-1], lf[row, 1:-1]
        s = flux(f, lf[row, 2:], c, lt[row, 2:]) + flux(f, lf[row, :-2], c, lt[row, :-2])
        s = s + flux(f, lf[other, 1:-1], c, lt[other, 1:-1])
        out[row, 1:-1] = s * step
    return out


def derivative_kernels(dx, scale):
    if scale == 1:
        kx, ky = cv2.getDerivKernels(dx, 1 - dx, 0, normalize=True, ktype=cv2.CV_32F)
        return kx.ravel(), ky.ravel()
    ksize = 3 + 2 * (scale - 1)
    w = F(F(10.0) / F(3.0))
    norm = F(F(1.0) / F(F(F(2.0) * F(scale)) * F(w + F(2.0))))
    smooth = np.zeros(ksize, np.float32)
    smooth[0], smooth[ksize // 2], smooth[-1] = norm, F(w * norm), norm
    diff = np.zeros(ksize, np.float32)
    diff[0], diff[-1] = -1, 1
    return (diff, smooth) if dx else (smooth, diff)


def scale_space(img):
    w, h = img.shape[1], img.shape[0]
    specs = level_specs(w, h)
    src = img.astype(np.float32) * F(1.0 / 255.0) + F(0)
    ksize = int(math.ceil(F(F(2.0) * F(F(1.0) + F(F(SOFFSET - F(0.8)) / F(0.3)))))) | 1
    lsmooth = [cv2.GaussianBlur(src, (ksize, ksize), float(SOFFSET), float(SOFFSET),
                                borderType=cv2.BORDER_REPLICATE)]
    lts = [lsmooth[0].copy()]
    fed = []
    ls = cv2.GaussianBlur(src, (5, 5), 1.0, 1.0, borderType=cv2.BORDER_REPLICATE)
    k = kcontrast(cv2.Scharr(ls, cv2.CV_32F, 1, 0), cv2.Scharr(ls, cv2.CV_32F, 0, 1))
    k0 = k
    for i in range(1, len(specs)):
        e, p = specs[i], specs[i - 1]
        if e["octave"] > p["octave"]:
            lt = cv2.resize(lts[-1], (e["width"], e["height"]), interpolation=cv2.INTER_AREA)
            k = F(k * F(0.75))
        else:
            lt = lts[-1].copy()
        sm = cv2.GaussianBlur(lt, (5, 5), 1.0, 1.0, borderType=cv2.BORDER_REPLICATE)
        lx, ly = cv2.Scharr(sm, cv2.CV_32F, 1, 0), cv2.Scharr(sm, cv2.CV_32F, 0, 1)
        k2inv = F(F(1.0) / F(k * k))
        lflow = (F(1.0) / (F(1.0) + (lx * lx + ly * ly) * k2inv)).astype(np.float32)
        tau = fed_tau(F(e["etime"] - p["etime"]))
        fed.append(tau)
        for t in tau:
            lt = (lt + nld_step(lt, lflow, F(t * F(0.5)))).astype(np.float32)
        lts.append(lt)
        lsmooth.append(sm)
    ldets = []
    for e, sm in zip(specs, lsmooth):
        s = e["sigma_size"]
        dxk = derivative_kernels(1, s)
        dyk = derivative_kernels(0, s)
        lx = cv2.sepFilter2D(sm, cv2.CV_32F, dxk[0], dxk[1])
        lxx = cv2.sepFilter2D(lx, cv2.CV_32F, dxk[0], dxk[1])
        lxy = cv2.sepFilter2D(lx, cv2.CV_32F, dyk[0], dyk[1])
        ly = cv2.sepFilter2D(sm, cv2.CV_32F, dyk[0], dyk[1])
        lyy = cv2.sepFilter2D(ly, cv2.CV_32F, dyk[0], dyk[1])
        ldets.append(((lxx * lyy - lxy * lxy) * F(s ** 4)).astype(np.float32))
    return specs, k0, fed, lts, ldets


def summary(a):
    a = np.ascontiguousarray(a, dtype="<f4")
    return dict(crc32=zlib.crc32(a.tobytes()), sum=float(a.astype(np.float64).sum()),
                max_abs=float(np.abs(a).max()))


def check_against_detector(img, specs, ldets):
    """The maxima above threshold of the rebuilt Ldet, per level, must include
    every keypoint cv2.AKAZE_create() reports on that level (at its rounded
    position), or the rebuild is not OpenCV's."""
    kps = cv2.AKAZE_create().detect(img, None)
    for kp in kps:
        e, ld = specs[kp.class_id], ldets[kp.class_id]
        r = float(1 << kp.octave)
        x, y = int(round(kp.pt[0] / r)), int(round(kp.pt[1] / r))
        window = ld[max(y - 1, 0):y + 2, max(x - 1, 0):x + 2]
        assert F(kp.response) in window, (kp.pt, kp.class_id)
    return len(kps)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--images", default=os.path.join(ROOT, "fixtures", "images"))
    ap.add_argument("--out", default=os.path.join(ROOT, "fixtures", "opencv", "akaze_stages"))
    ap.add_argument("--only", default="aero1,box,graf1,noise,tiny24,blank")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    cv2.setUseOptimized(False)
    os.makedirs(args.out, exist_ok=True)
    for stem in filter(None, args.only.split(",")):
        img = cv2.imread(os.path.join(args.images, stem + ".png"), cv2.IMREAD_GRAYSCALE)
        specs, k, fed, lts, ldets = scale_space(img)
        n = check_against_detector(img, specs, ldets)
        doc = dict(
            image=stem,
            levels=[dict(width=e["width"], height=e["height"], esigma_bits=bits(e["esigma"]),
                         sigma_size=e["sigma_size"], octave=e["octave"], border=e["border"])
                    for e in specs],
            kcontrast_bits=bits(k),
            fed=[[bits(t) for t in tau] for tau in fed],
            lt=[summary(a) for a in lts],
            ldet=[summary(a) for a in ldets],
        )
        buf = io.BytesIO()
        with gzip.GzipFile(fileobj=buf, mode="wb", mtime=0, filename="") as gz:
            gz.write(json.dumps(doc, separators=(",", ":")).encode())
        with open(os.path.join(args.out, stem + ".json.gz"), "wb") as f:
            f.write(buf.getvalue())
        print(f"{stem:14} {len(specs):2} levels  k={float(k):.6g}  {n} keypoints checked")


if __name__ == "__main__":
    main()
