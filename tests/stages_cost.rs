//! The stage capture costs the normal path nothing: `detect_and_compute`
//! of every detector on `box.png` makes the same number of allocations of
//! the same total size on every run, and prints them, so that a build
//! with the `stages` feature and one without can be compared
//! (`scripts/stages_cost.sh` runs this test both ways and diffs the
//! figures; under valgrind it also compares the instructions executed).
//!
//! A counting global allocator, in a test binary of its own so that no
//! other test's allocations are counted; each test holds [`SERIAL`] while
//! it runs, and detection runs on one one-thread pool that lives as long as
//! the binary, so the figures do not depend on how rayon splits the work
//! or on threads starting or ending.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock};
use vpr::image::GrayImage;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
static BYTES: AtomicUsize = AtomicUsize::new(0);
static SERIAL: Mutex<()> = Mutex::new(());

// SAFETY: every call forwards to `System` with the caller's layout; the
// counters are a side effect only.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        BYTES.fetch_add(layout.size(), Ordering::Relaxed);
        // SAFETY: the caller upholds `alloc`'s contract.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` was allocated by `alloc` above with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        BYTES.fetch_add(new_size, Ordering::Relaxed);
        // SAFETY: the caller upholds `realloc`'s contract.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static COUNTING: Counting = Counting;

fn box_image() -> GrayImage {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/images/box.png");
    let img = image::open(path).unwrap().into_luma8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    GrayImage::from_vec(w, h, img.into_raw()).unwrap()
}

/// (allocations, bytes) of one `detect_and_compute` of `spec` on `img`,
/// after a warm-up run.
fn cost(spec: &str, img: &GrayImage) -> (usize, usize) {
    let detector = vpr::features::detector(spec).unwrap();
    // One pool for the whole binary: a pool's threads starting or ending
    // during a measurement would be counted.
    static POOL: OnceLock<rayon::ThreadPool> = OnceLock::new();
    let pool = POOL.get_or_init(|| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
    });
    pool.install(|| {
        detector.detect_and_compute(img).unwrap();
        let (a0, b0) = (
            ALLOCATIONS.load(Ordering::Relaxed),
            BYTES.load(Ordering::Relaxed),
        );
        let f = detector.detect_and_compute(img).unwrap();
        let counts = (
            ALLOCATIONS.load(Ordering::Relaxed) - a0,
            BYTES.load(Ordering::Relaxed) - b0,
        );
        assert!(!f.keypoints.is_empty(), "{spec}");
        counts
    })
}

fn check(spec: &str) {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let img = box_image();
    let first = cost(spec, &img);
    let second = cost(spec, &img);
    assert_eq!(first, second, "{spec}: allocations differ between runs");
    assert!(first.0 > 0, "{spec}: the counter saw nothing");
    println!(
        "stages-cost {spec}: {} allocations, {} bytes",
        first.0, first.1
    );
}

#[test]
fn orb_allocates_the_same_every_run() {
    check("orb");
}

#[test]
fn brisk_allocates_the_same_every_run() {
    check("brisk");
}

#[test]
fn sift_allocates_the_same_every_run() {
    check("sift");
}

#[test]
fn akaze_allocates_the_same_every_run() {
    check("akaze");
}

#[test]
fn surf_allocates_the_same_every_run() {
    check("surf");
}
