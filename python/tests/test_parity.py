"""Every detector against the committed OpenCV 4.10 references, bit for bit.

The references (fixtures/opencv/, written by tools/opencv_reference.py and
tools/mask_reference.py with cv2 on its portable path) are compared field
by field as bits: keypoint count and order, every keypoint field, every
descriptor value. CI has no cv2; tools/compare_cv2.py compares with a live
one."""
import os

import numpy as np
import pytest

import vpr
from conftest import FIXTURES, assert_bit_exact, fixture_path, image, load_fixture, mask

IMAGES = sorted(n[:-4] for n in os.listdir(os.path.join(FIXTURES, "images")) if n.endswith(".png"))
FACTORIES = {
    "orb": vpr.ORB_create, "brisk": vpr.BRISK_create, "akaze": vpr.AKAZE_create, "sift": vpr.SIFT_create,
    "surf": vpr.xfeatures2d.SURF_create, "fast": vpr.FastFeatureDetector_create,
    "agast": vpr.AgastFeatureDetector_create,
}
KEYPOINTS_ONLY = {"fast", "agast"}


def run(det, name, img, m=None):
    if name in KEYPOINTS_ONLY:
        return det.detect(img, m), None
    return det.detectAndCompute(img, m)


@pytest.mark.parametrize("name", sorted(FACTORIES))
@pytest.mark.parametrize("stem", IMAGES)
def test_default_parameters(name, stem):
    kps, desc = run(FACTORIES[name](), name, image(stem))
    assert_bit_exact(kps, desc, load_fixture(fixture_path(name, stem)), f"{name} on {stem}")


@pytest.mark.parametrize("name", ["orb", "brisk", "akaze", "sift", "surf", "fast", "agast"])
@pytest.mark.parametrize("stem", ["box", "basketball1"])
def test_masks(name, stem):
    img, m = image(stem), mask(stem)
    det = FACTORIES[name]()
    kps, desc = run(det, name, img, m)
    assert_bit_exact(kps, desc, load_fixture(fixture_path("masked/" + name, stem)), f"{name} masked on {stem}")
    # detect() takes the mask by keyword too, and agrees with detectAndCompute.
    assert [k.pt for k in det.detect(img, mask=m)] == [k.pt for k in kps]
    assert len(kps) < len(run(det, name, img)[0])


@pytest.mark.parametrize("reference, make, stems", [
    ("masked/orb", vpr.ORB_create, ["graf1"]),
    ("masked/sift_nfeatures-200", lambda: vpr.SIFT_create(nfeatures=200), ["box"]),
])
def test_more_masks(reference, make, stems):
    for stem in stems:
        kps, desc = make().detectAndCompute(image(stem), mask(stem))
        assert_bit_exact(kps, desc, load_fixture(fixture_path(reference, stem)), f"{reference} on {stem}")


# Non-default parameters through cv2's keyword names (and vpr's enum values).
PARAMS = [
    ("orb_nfeatures-100_scale_factor-1.3", lambda: vpr.ORB_create(nfeatures=100, scaleFactor=1.3)),
    ("sift_contrast_threshold-0.03", lambda: vpr.SIFT_create(contrastThreshold=0.03)),
    ("sift_nfeatures-500", lambda: vpr.SIFT_create(500)),
    ("brisk_octaves-0", lambda: vpr.BRISK_create(octaves=0)),
    ("brisk_pattern_scale-1.5", lambda: vpr.BRISK_create(patternScale=1.5)),
    ("brisk_thresh-60", lambda: vpr.BRISK_create(60)),
    ("akaze_descriptor_type-mldb_upright_descriptor_size-160_descriptor_channels-2",
     lambda: vpr.AKAZE_create(descriptor_type=vpr.AKAZE_DESCRIPTOR_MLDB_UPRIGHT, descriptor_size=160,
                              descriptor_channels=2)),
    ("akaze_diffusivity-charbonnier", lambda: vpr.AKAZE_create(diffusivity=vpr.KAZE_DIFF_CHARBONNIER)),
    ("akaze_max_points-500", lambda: vpr.AKAZE_create(max_points=500)),
    ("akaze_threshold-0.003_n_octaves-2_n_octave_layers-3",
     lambda: vpr.AKAZE_create(threshold=0.003, nOctaves=2, nOctaveLayers=3)),
    ("surf_extended-true", lambda: vpr.SURF_create(extended=True)),
    ("surf_upright-true", lambda: vpr.SURF_create(upright=True)),
    ("fast_type-7_12_nonmax_suppression-false_threshold-30",
     lambda: vpr.FastFeatureDetector_create(30, False, vpr.FastFeatureDetector_TYPE_7_12)),
    ("fast_type-5_8", lambda: vpr.FastFeatureDetector_create(type=vpr.FastFeatureDetector_TYPE_5_8)),
    ("agast_type-agast_5_8_nonmax_suppression-false_threshold-5",
     lambda: vpr.AgastFeatureDetector_create(5, False, vpr.AgastFeatureDetector_AGAST_5_8)),
    ("agast_type-agast_7_12s", lambda: vpr.AgastFeatureDetector_create(type=vpr.AgastFeatureDetector.AGAST_7_12s)),
]


@pytest.mark.parametrize("folder, make", PARAMS, ids=[p[0] for p in PARAMS])
def test_non_default_parameters(folder, make):
    name = folder.split("_")[0]
    stems = sorted(n[:-8] for n in os.listdir(os.path.join(FIXTURES, "opencv", "params", folder)))
    for stem in stems:
        kps, desc = run(make(), name, image(stem))
        assert_bit_exact(kps, desc, load_fixture(fixture_path("params/" + folder, stem)), f"{folder} on {stem}")


def reference_keypoints(folder, stem):
    ref_k, _ = load_fixture(fixture_path(folder, stem))
    return [vpr.KeyPoint(*k.item()) for k in ref_k]


@pytest.mark.parametrize("name", ["orb", "sift", "brisk", "akaze", "surf"])
@pytest.mark.parametrize("stem", ["box", "graf1", "noise", "tiny24"])
def test_compute_on_opencv_keypoints(name, stem):
    """compute() drops, reorders and rewrites keypoints as cv2's does: ORB and
    SIFT give back their detect reference, the others their compute one."""
    folder = name if name in ("orb", "sift") else "compute/" + name
    kps, desc = FACTORIES[name]().compute(image(stem), reference_keypoints(name, stem))
    assert_bit_exact(kps, desc, load_fixture(fixture_path(folder, stem)), f"{name} compute on {stem}")


def test_detect_and_compute_with_provided_keypoints_is_compute():
    orb, img = vpr.ORB_create(), image("box")
    kps = reference_keypoints("orb", "box")
    a = orb.compute(img, kps)
    b = orb.detectAndCompute(img, None, useProvidedKeypoints=True, keypoints=kps)
    assert a[0] == b[0] and np.array_equal(a[1], b[1])
