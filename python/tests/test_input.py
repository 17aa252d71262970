"""Inputs as cv2 takes them, and clear errors for the rest: None for empty,
BGR, non-contiguous arrays, wrong dtypes and shapes, masks, cv2-style
keypoints, the parameter accessors."""
import numpy as np
import pytest

import vpr
from conftest import image, keypoint_array

ALL = [vpr.ORB_create, vpr.BRISK_create, vpr.AKAZE_create, vpr.SIFT_create, vpr.SURF_create,
       vpr.FastFeatureDetector_create, vpr.AgastFeatureDetector_create]
DESCRIBING = ALL[:5]


def same(a, b):
    """Two (keypoints, descriptors) results are identical."""
    assert np.array_equal(keypoint_array(a[0]), keypoint_array(b[0]))
    assert (a[1] is None and b[1] is None) or np.array_equal(a[1], b[1])


@pytest.mark.parametrize("make", DESCRIBING)
def test_no_keypoint_gives_an_empty_tuple_and_none(make):
    det = make()
    for img in (np.zeros((120, 160), np.uint8), np.zeros((0, 0), np.uint8), np.full((5, 7), 9, np.uint8)):
        kps, desc = det.detectAndCompute(img, None)
        assert kps == () and desc is None
    assert det.detect(np.zeros((50, 50), np.uint8)) == ()
    assert det.compute(image("box"), []) == ((), None)


@pytest.mark.parametrize("make", DESCRIBING)
def test_descriptor_types_are_cv2s(make):
    det = make()
    kps, desc = det.detectAndCompute(image("box"), None)
    assert isinstance(kps, tuple) and isinstance(kps[0], vpr.KeyPoint)
    binary = det.descriptorType() == vpr.CV_8U
    assert desc.dtype == (np.uint8 if binary else np.float32)
    assert desc.shape == (len(kps), det.descriptorSize()) and desc.flags.c_contiguous
    assert det.defaultNorm() == (vpr.NORM_HAMMING if binary else vpr.NORM_L2)


@pytest.mark.parametrize("make", ALL)
def test_bgr_input_is_converted_as_cv2_does(make):
    """A BGR image gives what its COLOR_BGR2GRAY conversion gives:
    (3735·B + 19235·G + 9798·R + 2¹⁴) >> 15, computed here in numpy."""
    gray = image("box")
    rng = np.random.default_rng(7)
    noise = rng.integers(-40, 40, size=gray.shape + (3,))
    bgr = np.clip(gray[..., None].astype(int) + noise, 0, 255).astype(np.uint8)
    b, g, r = (bgr[..., i].astype(np.uint32) for i in range(3))
    converted = ((3735 * b + 19235 * g + 9798 * r + (1 << 14)) >> 15).astype(np.uint8)
    det = make()
    same((det.detect(bgr), None), (det.detect(converted), None))
    bgra = np.concatenate([bgr, np.full(gray.shape + (1,), 200, np.uint8)], axis=2)
    same((det.detect(bgra), None), (det.detect(converted), None))
    same((det.detect(gray[..., None]), None), (det.detect(gray), None))


@pytest.mark.parametrize("make", ALL)
def test_non_contiguous_arrays_are_copied(make):
    det = make()
    base = image("graf1")
    strided = base[::2, ::2]
    fortran = np.asfortranarray(base)
    flipped = base[::-1, :]
    for view in (strided, fortran, flipped):
        assert not view.flags.c_contiguous
        same((det.detect(view), None), (det.detect(np.ascontiguousarray(view)), None))
    assert fortran.flags.f_contiguous and not fortran.flags.c_contiguous


@pytest.mark.parametrize("bad, error", [
    (np.zeros((40, 40), np.float32), TypeError),
    (np.zeros((40, 40), np.int16), TypeError),
    (np.zeros((40, 40), np.float64), TypeError),
    (np.zeros((40, 40), bool), TypeError),
    ([[0] * 40] * 40, TypeError),
    ("image.png", TypeError),
    (None, TypeError),
    (np.zeros(40, np.uint8), ValueError),
    (np.zeros((40, 40, 2), np.uint8), ValueError),
    (np.zeros((40, 40, 5), np.uint8), ValueError),
    (np.zeros((2, 40, 40, 3), np.uint8), ValueError),
])
def test_wrong_images_raise_clear_errors(bad, error):
    for make in ALL:
        with pytest.raises(error, match="image"):
            make().detect(bad)
    with pytest.raises(error, match="image"):
        vpr.ORB_create().detectAndCompute(bad, None)


def test_wrong_masks_raise_clear_errors():
    img = image("box")
    h, w = img.shape
    cases = [(np.ones((h, w), np.float32), TypeError), (np.ones((h, w - 1), np.uint8), ValueError),
             (np.ones((h + 1, w), np.uint8), ValueError), (np.ones((h, w, 3), np.uint8), ValueError),
             ([[1]], TypeError)]
    for make in ALL:
        for m, error in cases:
            with pytest.raises(error, match="mask"):
                make().detect(img, m)
    full = np.full((h, w), 255, np.uint8)
    same(vpr.ORB_create().detectAndCompute(img, full), vpr.ORB_create().detectAndCompute(img, None))
    assert vpr.ORB_create().detect(img, np.zeros((h, w), np.uint8)) == ()


def test_keypoint_only_detectors_refuse_descriptors():
    fast = vpr.FastFeatureDetector_create()
    with pytest.raises(vpr.error, match="keypoints only"):
        fast.detectAndCompute(image("box"), None)
    with pytest.raises(vpr.error):
        fast.compute(image("box"), fast.detect(image("box")))
    assert fast.descriptorSize() == 0


class Cv2LikeKeyPoint:
    """What compute() reads of a cv2.KeyPoint."""

    def __init__(self, k):
        self.pt, self.size, self.angle = k.pt, k.size, k.angle
        self.response, self.octave, self.class_id = k.response, k.octave, k.class_id


def test_compute_takes_foreign_keypoints_and_keypoint_round_trips():
    orb, img = vpr.ORB_create(), image("box")
    kps, desc = orb.detectAndCompute(img, None)
    foreign = [Cv2LikeKeyPoint(k) for k in kps]
    same(orb.compute(img, foreign), (kps, desc))
    # Out of octave order, cv2 regroups them by octave, keeping their order within each.
    perm = sorted(reversed(range(len(kps))), key=lambda i: kps[i].octave)
    same(orb.compute(img, tuple(reversed(kps))), (tuple(kps[i] for i in perm), desc[perm]))
    k = vpr.KeyPoint(1.5, 2.25, 7.0, 45.0, 0.5, 2, 3)
    assert (k.pt, k.size, k.angle, k.response, k.octave, k.class_id) == ((1.5, 2.25), 7.0, 45.0, 0.5, 2, 3)
    assert vpr.KeyPoint.from_cv2(Cv2LikeKeyPoint(k)) == k
    d = vpr.KeyPoint()
    assert (d.pt, d.size, d.angle, d.response, d.octave, d.class_id) == ((0.0, 0.0), 0.0, -1.0, 0.0, 0, -1)
    k.pt = (3.0, 4.0)
    assert k.pt == (3.0, 4.0)
    with pytest.raises(TypeError, match="pt"):
        orb.compute(img, [object()])
    with pytest.raises(TypeError):
        orb.compute(img, 5)


def test_keypoint_converts_to_and_from_cv2():
    cv2 = pytest.importorskip("cv2")  # CI has no cv2; tools/compare_cv2.py covers this there
    k = vpr.KeyPoint(1.5, 2.25, 7.0, 45.0, 0.5, 2, 3)
    c = k.to_cv2()
    assert isinstance(c, cv2.KeyPoint) and vpr.KeyPoint.from_cv2(c) == k


def test_getters_setters_and_describe():
    orb = vpr.ORB_create()
    assert orb.getMaxFeatures() == 500 and orb.getScoreType() == vpr.ORB_HARRIS_SCORE
    orb.setMaxFeatures(100)
    orb.setScoreType(vpr.ORB_FAST_SCORE)
    assert orb.getMaxFeatures() == 100 and "nfeatures=100" in orb.spec and "score_type=fast" in orb.spec
    same(orb.detectAndCompute(image("box"), None),
         vpr.ORB_create(100, scoreType=vpr.ORB_FAST_SCORE).detectAndCompute(image("box"), None))
    with pytest.raises(ValueError):
        orb.setWTA_K(7)
    assert orb.getWTA_K() == 2  # a rejected value leaves the detector as it was
    assert orb.getDefaultName() == "Feature2D.ORB"
    table = vpr.describe("orb")
    assert [p["name"] for p in table][:3] == ["nfeatures", "scaleFactor", "nlevels"]
    assert {p["getter"] for p in table} >= {"getMaxFeatures", "getWTA_K", "getFastThreshold"}
    for name in ("ORB", "brisk", "AKAZE", "sift", "surf", "FastFeatureDetector", "agast"):
        for p in vpr.describe(name):
            assert p["key"] in vpr.canonical(name.lower().replace("featuredetector", ""))
    with pytest.raises(ValueError):
        vpr.describe("harris")
    sift = vpr.SIFT_create()
    sift.setNFeatures(10)
    assert len(sift.detect(image("box"))) in range(10, 13)  # retainBest keeps ties
    assert vpr.SURF_create().getHessianThreshold() == 100.0
    assert vpr.xfeatures2d.SURF_create(upright=True).getUpright() is True


def test_bad_parameters_raise():
    with pytest.raises(ValueError):
        vpr.ORB_create(scaleFactor=0.5)
    with pytest.raises(TypeError):
        vpr.ORB_create(nfeatures=1.5)
    with pytest.raises(TypeError):
        vpr.ORB_create(nfeatures="many")
    with pytest.raises(ValueError, match="not supported"):
        vpr.AKAZE_create(descriptor_type=vpr.AKAZE_DESCRIPTOR_KAZE)
    with pytest.raises(ValueError, match="not supported"):
        vpr.SIFT_create(enable_precise_upscale=True)
    with pytest.raises(ValueError):
        vpr.FastFeatureDetector_create(type=9)
    with pytest.raises(ValueError):
        vpr.Feature2D("harris")


def test_imread_reads_gray():
    img = image("box")
    assert img.dtype == np.uint8 and img.shape == (223, 324) and img.flags.c_contiguous
    with pytest.raises(vpr.error):
        vpr.imread("/nonexistent.png")


def test_threads_setting_changes_no_value():
    img = image("graf1")
    ref = vpr.SIFT_create().detectAndCompute(img, None)
    try:
        for n in (1, 0, 3):
            vpr.setNumThreads(n)
            assert vpr.getNumThreads() == max(n, 1)
            same(vpr.SIFT_create().detectAndCompute(img, None), ref)
    finally:
        vpr.setNumThreads(-1)
    assert vpr.getNumThreads() >= 1
