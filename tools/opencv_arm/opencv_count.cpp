// The OpenCV side of tools/arm_insn_count.py as a static aarch64 binary, for
// the detector the opencv-python-headless wheel lacks (SURF, nonfree), linked
// by tools/build_opencv_nonfree_aarch64.sh against its cross build of OpenCV
// 4.10 + opencv_contrib. It does what arm_insn_count.py's OPENCV_SCRIPT does:
// read every PNG as grayscale, create the detector with OpenCV's defaults
// (the parameters vpr's defaults reproduce), one thread, and per image a
// warm-up and R detectAndCompute runs, then R batches over all images, so
// 1 + 2R extractions per image and the R = 2 minus R = 1 difference is 2.
//
// Usage: opencv_count [--dump] DETECTOR REPEAT IMAGE...
//   DETECTOR: surf, sift, orb, brisk or akaze.
// Prints, per image, the warm-up extraction's keypoint count and an FNV-1a
// 64-bit hash of its keypoints (x, y, size, angle, response as float bits,
// octave, class_id) and descriptor bytes, so a run can be compared with
// another build; --dump prints every keypoint and descriptor value as well
// (C99 hex floats, exact), which tools/opencv_arm/check_surf.py compares with
// the x86 nonfree build of tools/build_opencv_nonfree.sh.
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/xfeatures2d/nonfree.hpp>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

namespace {

struct Fnv {
    uint64_t h = 1469598103934665603ull;
    void add(const void* p, size_t n) {
        const unsigned char* b = static_cast<const unsigned char*>(p);
        for (size_t i = 0; i < n; i++) {
            h ^= b[i];
            h *= 1099511628211ull;
        }
    }
};

cv::Ptr<cv::Feature2D> make(const std::string& name) {
    if (name == "surf") return cv::xfeatures2d::SURF::create();
    if (name == "sift") return cv::SIFT::create();
    if (name == "orb") return cv::ORB::create();
    if (name == "brisk") return cv::BRISK::create();
    if (name == "akaze") return cv::AKAZE::create();
    return nullptr;
}

void report(const std::string& path, const std::vector<cv::KeyPoint>& kps, const cv::Mat& desc,
            bool dump) {
    Fnv f;
    for (const cv::KeyPoint& k : kps) {
        const float v[5] = {k.pt.x, k.pt.y, k.size, k.angle, k.response};
        const int32_t i[2] = {k.octave, k.class_id};
        f.add(v, sizeof v);
        f.add(i, sizeof i);
    }
    for (int r = 0; r < desc.rows; r++) f.add(desc.ptr(r), desc.cols * desc.elemSize());
    std::printf("%s keypoints %zu descriptors %dx%d type %d fnv64 %016llx\n", path.c_str(), kps.size(),
                desc.rows, desc.cols, desc.type(), static_cast<unsigned long long>(f.h));
    if (!dump) return;
    for (size_t n = 0; n < kps.size(); n++) {
        const cv::KeyPoint& k = kps[n];
        std::printf("kp %a %a %a %a %a %d %d\n", k.pt.x, k.pt.y, k.size, k.angle, k.response, k.octave,
                    k.class_id);
        std::printf("d");
        for (int c = 0; c < desc.cols; c++) {
            if (desc.depth() == CV_32F)
                std::printf(" %a", desc.at<float>(static_cast<int>(n), c));
            else
                std::printf(" %d", desc.at<unsigned char>(static_cast<int>(n), c));
        }
        std::printf("\n");
    }
}

}  // namespace

int main(int argc, char** argv) {
    int a = 1;
    const bool dump = a < argc && std::strcmp(argv[a], "--dump") == 0;
    if (dump) a++;
    if (argc - a < 3) {
        std::fprintf(stderr, "usage: %s [--dump] surf|sift|orb|brisk|akaze REPEAT IMAGE...\n", argv[0]);
        return 2;
    }
    const std::string name = argv[a];
    char* end = nullptr;
    const long repeat = std::strtol(argv[a + 1], &end, 10);
    if (*end != '\0' || repeat < 0) {
        std::fprintf(stderr, "REPEAT must be a non-negative integer, not %s\n", argv[a + 1]);
        return 2;
    }
    cv::Ptr<cv::Feature2D> det = make(name);
    if (!det) {
        std::fprintf(stderr, "unknown detector %s\n", name.c_str());
        return 2;
    }
    cv::setNumThreads(1);
    std::vector<std::string> paths(argv + a + 2, argv + argc);
    std::vector<cv::Mat> images;
    for (const std::string& p : paths) {
        cv::Mat img = cv::imread(p, cv::IMREAD_GRAYSCALE);
        if (img.empty()) {
            std::fprintf(stderr, "%s: cannot read it as an image\n", p.c_str());
            return 1;
        }
        images.push_back(img);
    }
    std::vector<cv::KeyPoint> kps;
    cv::Mat desc;
    // As `vpr bench --repeat R`: per image a warm-up and R runs, then R batches.
    for (size_t i = 0; i < images.size(); i++) {
        det->detectAndCompute(images[i], cv::noArray(), kps, desc);
        report(paths[i], kps, desc, dump);
        for (long r = 0; r < repeat; r++) det->detectAndCompute(images[i], cv::noArray(), kps, desc);
    }
    for (long r = 0; r < repeat; r++)
        for (const cv::Mat& img : images) det->detectAndCompute(img, cv::noArray(), kps, desc);
    return 0;
}
