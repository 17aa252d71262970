//! After warm-up, `Localiser::push` holds no heap memory that grows with
//! the number of frames: a counting global allocator tracks the live bytes
//! over 10,000 frames, with verification and sequence matching on.
//!
//! A test binary of its own, so no other test's allocations are counted.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicIsize, Ordering};
use vpr::dataset::{synthetic::TrainingSource, ImageSource, MemorySource};
use vpr::image::GrayImage;
use vpr::localise::{Localiser, LocaliserParams};
use vpr::map::{train_vocabulary, Map, MapParams};

struct Counting;

static LIVE: AtomicIsize = AtomicIsize::new(0);

// SAFETY: every call forwards to `System` with the caller's layout; the
// counter is a side effect only.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LIVE.fetch_add(layout.size() as isize, Ordering::Relaxed);
        // SAFETY: the caller upholds `alloc`'s contract.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size() as isize, Ordering::Relaxed);
        // SAFETY: `ptr` was allocated by `alloc` above with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LIVE.fetch_add(
            new_size as isize - layout.size() as isize,
            Ordering::Relaxed,
        );
        // SAFETY: the caller upholds `realloc`'s contract.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static COUNTING: Counting = Counting;

/// A `w × h` window of `image` at `(x, y)`.
fn crop(image: &GrayImage, x: usize, y: usize, w: usize, h: usize) -> GrayImage {
    let data = (y..y + h)
        .flat_map(|r| image.row(r)[x..x + w].iter().copied())
        .collect();
    GrayImage::from_vec(w, h, data).unwrap()
}

#[test]
fn push_does_not_grow_the_heap_over_10000_frames() {
    let detector = vpr::features::detector("orb:nfeatures=60").unwrap();
    let params = MapParams {
        words: 8,
        ..MapParams::for_detector(&detector.spec()).unwrap()
    };
    let photos = TrainingSource;
    let vocab = train_vocabulary(&params, detector.as_ref(), &photos).unwrap();
    let photo = photos.load(0).unwrap();
    let (w, h) = (96, 72);
    let refs = MemorySource {
        images: (0..12)
            .map(|i| (format!("r{i}"), crop(&photo, 8 * i, 10, w, h)))
            .collect(),
    };
    let map = Map::build_verified(&params, vocab, detector.as_ref(), &refs, 40).unwrap();
    // The frames: references shifted by a few pixels, and a blank one.
    let mut frames: Vec<GrayImage> = (0..11).map(|i| crop(&photo, 8 * i + 3, 12, w, h)).collect();
    frames.push(GrayImage::filled(w, h, 128));
    let mut localiser = Localiser::new(
        map,
        LocaliserParams {
            candidates: 6,
            verify: 3,
            sequence: 5,
            ..LocaliserParams::default()
        },
    )
    .unwrap();
    let warm_up = 4 * frames.len();
    let mut verified = 0;
    let mut after_warm_up = 0;
    for t in 0..10_000 {
        let fix = localiser.push(&frames[t % frames.len()]).unwrap();
        verified += usize::from(fix.inliers > 0);
        let live = LIVE.load(Ordering::Relaxed);
        if t + 1 == warm_up {
            after_warm_up = live;
        } else if t + 1 > warm_up {
            assert_eq!(live, after_warm_up, "frame {t}: live heap bytes changed");
        }
    }
    // The loop did real work: most frames were verified.
    assert!(verified > 5_000, "{verified}");
}
