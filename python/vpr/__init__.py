"""vpr: OpenCV 4.10's feature detectors bit for bit, with no OpenCV, and
visual place recognition.

A drop-in for cv2's detectors: replace ``cv2.`` by ``vpr.`` and get the same
keypoints and descriptors::

    import vpr
    orb = vpr.ORB_create(nfeatures=1000)
    keypoints, descriptors = orb.detectAndCompute(gray, None)

Every factory takes cv2's keyword names and defaults, every detector has
cv2's getters and setters, ``detect(image, mask=None)``,
``compute(image, keypoints)`` and ``detectAndCompute(image, mask)``.
``describe(name)`` lists a detector's parameters. The pipeline --
``Vocabulary``, ``vlad``, ``Map`` -- reads and writes the ``vpr`` CLI's files,
and ``Localiser`` answers a stream of frames as ``vpr localise`` does.
"""
from ._vpr import (  # noqa: F401
    Feature2D,
    Fix,
    KeyPoint,
    Localisation,
    Localiser,
    Map,
    Vocabulary,
    canonical,
    error,
    getNumThreads,
    imread,
    setNumThreads,
    vlad,
)

__all__ = [
    "KeyPoint", "Feature2D", "Localisation", "Localiser", "Fix", "Map", "Vocabulary", "error", "canonical",
    "getNumThreads", "setNumThreads", "vlad", "describe", "imread",
    "ORB", "BRISK", "AKAZE", "SIFT", "SURF", "FastFeatureDetector", "AgastFeatureDetector",
    "ORB_create", "BRISK_create", "AKAZE_create", "SIFT_create", "SURF_create",
    "FastFeatureDetector_create", "AgastFeatureDetector_create", "xfeatures2d",
]

# cv2's enumerations, under cv2's module-level names.
ORB_HARRIS_SCORE, ORB_FAST_SCORE = 0, 1
FAST_FEATURE_DETECTOR_TYPE_5_8, FAST_FEATURE_DETECTOR_TYPE_7_12, FAST_FEATURE_DETECTOR_TYPE_9_16 = 0, 1, 2
FastFeatureDetector_TYPE_5_8, FastFeatureDetector_TYPE_7_12, FastFeatureDetector_TYPE_9_16 = 0, 1, 2
AgastFeatureDetector_AGAST_5_8, AgastFeatureDetector_AGAST_7_12d = 0, 1
AgastFeatureDetector_AGAST_7_12s, AgastFeatureDetector_OAST_9_16 = 2, 3
AKAZE_DESCRIPTOR_KAZE_UPRIGHT, AKAZE_DESCRIPTOR_KAZE = 2, 3
AKAZE_DESCRIPTOR_MLDB_UPRIGHT, AKAZE_DESCRIPTOR_MLDB = 4, 5
KAZE_DIFF_PM_G1, KAZE_DIFF_PM_G2, KAZE_DIFF_WEICKERT, KAZE_DIFF_CHARBONNIER = 0, 1, 2, 3
CV_8U, CV_32F = 0, 5
NORM_L2, NORM_HAMMING = 4, 6


class _Param:
    """One parameter: cv2's keyword, vpr's spec key, the default, cv2's
    getter/setter suffix, and for enumerations cv2's int -> vpr's name."""

    def __init__(self, cv2_name, key, default, accessor, kind, choices=None, doc=""):
        self.cv2_name, self.key, self.default = cv2_name, key, default
        self.accessor, self.kind, self.choices, self.doc = accessor, kind, choices, doc

    def spec_value(self, value):
        """`value` in the spec's spelling; TypeError / ValueError if cv2 would reject it."""
        if self.choices is not None:
            if isinstance(value, bool) or not isinstance(value, int) and not hasattr(value, "__index__"):
                raise TypeError(f"{self.cv2_name} must be an int (a cv2 enum value), got {value!r}")
            value = int(value)
            if value not in self.choices:
                raise ValueError(f"{self.cv2_name}={value} is not supported; vpr has "
                                 + ", ".join(f"{k} ({v})" for k, v in self.choices.items()))
            return self.choices[value]
        if self.kind is bool:
            if not isinstance(value, (bool, int)) and not hasattr(value, "__index__"):
                raise TypeError(f"{self.cv2_name} must be a bool, got {value!r}")
            return "true" if value else "false"
        if self.kind is int:
            if isinstance(value, float) or not hasattr(value, "__index__"):
                raise TypeError(f"{self.cv2_name} must be an int, got {value!r}")
            return str(int(value))
        if not isinstance(value, (int, float)) and not hasattr(value, "__float__"):
            raise TypeError(f"{self.cv2_name} must be a number, got {value!r}")
        return repr(float(value))


class _Detector(Feature2D):
    """A cv2-style detector: a registry detector plus cv2's parameter accessors."""

    _NAME = ""
    _CV2 = ""
    _PARAMS = ()
    _FIXED = ()  # cv2 arguments vpr accepts only at one value: (name, value, why)

    @classmethod
    def _create(cls, args):
        for name, value, why in cls._FIXED:
            if name in args and args[name] != value:
                raise ValueError(f"{cls._CV2}: {name}={args[name]!r} is not supported ({why})")
        values = {p.cv2_name: args[p.cv2_name] for p in cls._PARAMS}
        det = cls(cls._spec(values))
        det._values = values
        return det

    @classmethod
    def _spec(cls, values):
        items = ",".join(f"{p.key}={p.spec_value(values[p.cv2_name])}" for p in cls._PARAMS)
        return f"{cls._NAME}:{items}"

    def _get(self, name):
        return self._values[name]

    def _set(self, name, value):
        values = dict(self._values, **{name: value})
        self._set_spec(self._spec(values))
        self._values = values

    def getDefaultName(self):
        """``Algorithm::getDefaultName()``."""
        return f"Feature2D.{self._CV2}"

    def __repr__(self):
        return f"<vpr.{type(self).__name__} {self.spec}>"

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        for p in cls._PARAMS:
            def getter(self, _n=p.cv2_name):
                return self._get(_n)

            def setter(self, value, _n=p.cv2_name):
                self._set(_n, value)

            getter.__doc__ = f"``{cls._CV2}::get{p.accessor}()``: {p.doc}"
            setter.__doc__ = f"``{cls._CV2}::set{p.accessor}()``: {p.doc}"
            setattr(cls, f"get{p.accessor}", getter)
            setattr(cls, f"set{p.accessor}", setter)


class ORB(_Detector):
    """``cv2.ORB`` (``features2d/src/orb.cpp``)."""
    _NAME, _CV2 = "orb", "ORB"
    HARRIS_SCORE, FAST_SCORE = 0, 1
    _PARAMS = (
        _Param("nfeatures", "nfeatures", 500, "MaxFeatures", int, doc="maximum number of keypoints"),
        _Param("scaleFactor", "scale_factor", 1.2, "ScaleFactor", float, doc="pyramid decimation ratio (> 1)"),
        _Param("nlevels", "nlevels", 8, "NLevels", int, doc="number of pyramid levels"),
        _Param("edgeThreshold", "edge_threshold", 31, "EdgeThreshold", int, doc="border where no keypoint is detected"),
        _Param("firstLevel", "first_level", 0, "FirstLevel", int, doc="pyramid level of the input image"),
        _Param("WTA_K", "wta_k", 2, "WTA_K", int, doc="points per BRIEF comparison (2, 3, 4)"),
        _Param("scoreType", "score_type", 0, "ScoreType", int, {0: "harris", 1: "fast"},
               doc="ORB_HARRIS_SCORE (0) or ORB_FAST_SCORE (1)"),
        _Param("patchSize", "patch_size", 31, "PatchSize", int, doc="oriented BRIEF patch side"),
        _Param("fastThreshold", "fast_threshold", 20, "FastThreshold", int, doc="FAST threshold"),
    )


class BRISK(_Detector):
    """``cv2.BRISK`` (``features2d/src/brisk.cpp``)."""
    _NAME, _CV2 = "brisk", "BRISK"
    _PARAMS = (
        _Param("thresh", "thresh", 30, "Threshold", int, doc="AGAST detection threshold"),
        _Param("octaves", "octaves", 3, "Octaves", int, doc="detection octaves (0: single scale)"),
        _Param("patternScale", "pattern_scale", 1.0, "PatternScale", float, doc="scale of the sampling pattern"),
    )


class AKAZE(_Detector):
    """``cv2.AKAZE`` (``features2d/src/akaze.cpp``, ``kaze/AKAZEFeatures.cpp``)."""
    _NAME, _CV2 = "akaze", "AKAZE"
    DESCRIPTOR_KAZE_UPRIGHT, DESCRIPTOR_KAZE, DESCRIPTOR_MLDB_UPRIGHT, DESCRIPTOR_MLDB = 2, 3, 4, 5
    _PARAMS = (
        _Param("descriptor_type", "descriptor_type", 5, "DescriptorType", int,
               {4: "mldb_upright", 5: "mldb"}, doc="AKAZE_DESCRIPTOR_MLDB (5) or _MLDB_UPRIGHT (4)"),
        _Param("descriptor_size", "descriptor_size", 0, "DescriptorSize", int, doc="bits (0: full)"),
        _Param("descriptor_channels", "descriptor_channels", 3, "DescriptorChannels", int, doc="1, 2 or 3"),
        _Param("threshold", "threshold", 0.001, "Threshold", float, doc="detector response threshold"),
        _Param("nOctaves", "n_octaves", 4, "NOctaves", int, doc="maximum octave evolution"),
        _Param("nOctaveLayers", "n_octave_layers", 4, "NOctaveLayers", int, doc="sublevels per octave"),
        _Param("diffusivity", "diffusivity", 1, "Diffusivity", int,
               {0: "pm_g1", 1: "pm_g2", 2: "weickert", 3: "charbonnier"}, doc="KAZE_DIFF_* (default PM_G2)"),
        _Param("max_points", "max_points", -1, "MaxPoints", int, doc="keypoint cap (-1: none)"),
    )


class SIFT(_Detector):
    """``cv2.SIFT`` (``features2d/src/sift.dispatch.cpp``, ``sift.simd.hpp``)."""
    _NAME, _CV2 = "sift", "SIFT"
    _PARAMS = (
        _Param("nfeatures", "nfeatures", 0, "NFeatures", int, doc="best keypoints kept (0: all)"),
        _Param("nOctaveLayers", "n_octave_layers", 3, "NOctaveLayers", int, doc="layers per octave"),
        _Param("contrastThreshold", "contrast_threshold", 0.04, "ContrastThreshold", float, doc="contrast threshold"),
        _Param("edgeThreshold", "edge_threshold", 10.0, "EdgeThreshold", float, doc="edge threshold"),
        _Param("sigma", "sigma", 1.6, "Sigma", float, doc="sigma of the base blur"),
    )
    _FIXED = (("enable_precise_upscale", False, "vpr reproduces the default upscale only"),
              ("descriptorType", CV_32F, "vpr's SIFT descriptors are float32"))


class SURF(_Detector):
    """``cv2.xfeatures2d.SURF`` (``opencv_contrib/modules/xfeatures2d/src/surf.cpp``)."""
    _NAME, _CV2 = "surf", "SURF"
    _PARAMS = (
        _Param("hessianThreshold", "hessian_threshold", 100.0, "HessianThreshold", float, doc="Hessian threshold"),
        _Param("nOctaves", "n_octaves", 4, "NOctaves", int, doc="pyramid octaves"),
        _Param("nOctaveLayers", "n_octave_layers", 3, "NOctaveLayers", int, doc="layers per octave"),
        _Param("extended", "extended", False, "Extended", bool, doc="128-value descriptors"),
        _Param("upright", "upright", False, "Upright", bool, doc="no orientation"),
    )


class FastFeatureDetector(_Detector):
    """``cv2.FastFeatureDetector`` (``features2d/src/fast.cpp``): keypoints only."""
    _NAME, _CV2 = "fast", "FastFeatureDetector"
    TYPE_5_8, TYPE_7_12, TYPE_9_16 = 0, 1, 2
    _PARAMS = (
        _Param("threshold", "threshold", 10, "Threshold", int, doc="intensity threshold"),
        _Param("nonmaxSuppression", "nonmax_suppression", True, "NonmaxSuppression", bool,
               doc="non-maximum suppression"),
        _Param("type", "type", 2, "Type", int, {0: "5_8", 1: "7_12", 2: "9_16"}, doc="TYPE_5_8, _7_12, _9_16"),
    )


class AgastFeatureDetector(_Detector):
    """``cv2.AgastFeatureDetector`` (``features2d/src/agast.cpp``): keypoints only."""
    _NAME, _CV2 = "agast", "AgastFeatureDetector"
    AGAST_5_8, AGAST_7_12d, AGAST_7_12s, OAST_9_16 = 0, 1, 2, 3
    _PARAMS = (
        _Param("threshold", "threshold", 10, "Threshold", int, doc="intensity threshold"),
        _Param("nonmaxSuppression", "nonmax_suppression", True, "NonmaxSuppression", bool,
               doc="non-maximum suppression"),
        _Param("type", "type", 3, "Type", int,
               {0: "agast_5_8", 1: "agast_7_12d", 2: "agast_7_12s", 3: "oast_9_16"},
               doc="AGAST_5_8, AGAST_7_12d, AGAST_7_12s, OAST_9_16"),
    )


def ORB_create(nfeatures=500, scaleFactor=1.2, nlevels=8, edgeThreshold=31, firstLevel=0, WTA_K=2,
               scoreType=ORB_HARRIS_SCORE, patchSize=31, fastThreshold=20):
    """``cv2.ORB_create``: ORB, bit-exact with OpenCV 4.10."""
    return ORB._create(locals())


def BRISK_create(thresh=30, octaves=3, patternScale=1.0):
    """``cv2.BRISK_create``: BRISK, bit-exact with OpenCV 4.10."""
    return BRISK._create(locals())


def AKAZE_create(descriptor_type=AKAZE_DESCRIPTOR_MLDB, descriptor_size=0, descriptor_channels=3,
                 threshold=0.001, nOctaves=4, nOctaveLayers=4, diffusivity=KAZE_DIFF_PM_G2, max_points=-1):
    """``cv2.AKAZE_create``: AKAZE (MLDB descriptors), bit-exact with OpenCV 4.10."""
    return AKAZE._create(locals())


def SIFT_create(nfeatures=0, nOctaveLayers=3, contrastThreshold=0.04, edgeThreshold=10.0, sigma=1.6,
                enable_precise_upscale=False, descriptorType=CV_32F):
    """``cv2.SIFT_create``: SIFT, bit-exact with OpenCV 4.10's portable path
    (``cv2.setUseOptimized(False)``; the AVX2 build differs in the last bits)."""
    return SIFT._create(locals())


def SURF_create(hessianThreshold=100.0, nOctaves=4, nOctaveLayers=3, extended=False, upright=False):
    """``cv2.xfeatures2d.SURF_create``: SURF, bit-exact with OpenCV 4.10's contrib module."""
    return SURF._create(locals())


def FastFeatureDetector_create(threshold=10, nonmaxSuppression=True,
                               type=FastFeatureDetector_TYPE_9_16):  # noqa: A002 (cv2's name)
    """``cv2.FastFeatureDetector_create``: FAST corners, bit-exact with OpenCV 4.10."""
    return FastFeatureDetector._create(locals())


def AgastFeatureDetector_create(threshold=10, nonmaxSuppression=True,
                                type=AgastFeatureDetector_OAST_9_16):  # noqa: A002 (cv2's name)
    """``cv2.AgastFeatureDetector_create``: AGAST corners, bit-exact with OpenCV 4.10."""
    return AgastFeatureDetector._create(locals())


class xfeatures2d:  # noqa: N801 (cv2's module name)
    """``cv2.xfeatures2d``: the contrib detectors (SURF)."""
    SURF = SURF
    SURF_create = staticmethod(SURF_create)


_CLASSES = {c._NAME: c for c in (ORB, BRISK, AKAZE, SIFT, SURF, FastFeatureDetector, AgastFeatureDetector)}


def describe(name):
    """The parameter table of a detector (``"orb"``, ``"ORB"``, ... or a
    class): one dict per parameter with cv2's keyword, vpr's spec key, the
    default, cv2's getter and setter, and the accepted enum values."""
    if isinstance(name, type) and issubclass(name, _Detector):
        cls = name
    else:
        key = str(name).lower().replace("featuredetector", "")
        cls = _CLASSES.get(key)
        if cls is None:
            raise ValueError(f"unknown detector {name!r}; vpr has {', '.join(_CLASSES)}")
    return [{"name": p.cv2_name, "key": p.key, "default": p.default, "getter": f"get{p.accessor}",
             "setter": f"set{p.accessor}", "choices": dict(p.choices) if p.choices else None, "doc": p.doc}
            for p in cls._PARAMS]
