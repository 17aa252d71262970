"""The GIL is released while a detector runs, so Python threads overlap.

Two measurements, both with one thread per call (setNumThreads(1)):

1. The ratio reported: the wall time of two Python threads each making N
   ORB calls on a 640×480 image over that of one thread making N. Two idle
   cores give about 1; a held GIL gives 2. It is printed, not asserted:
   on the shared 2-core machine the scheduler gives each session a fair
   share of the CPU whatever its thread count, so two threads get no more
   CPU than one and the ratio is about 2 (measured 1.9–2.2) even with the
   GIL released. No wall-clock bound can tell the two cases apart there.

2. What is checked does not depend on how much CPU the process gets:
   while one thread is inside a single long SIFT call, does the main
   thread run Python at all? It stamps the time in a pure-Python loop. A
   held GIL lets it run only at the edges of the call (the GIL changes hands
   at most every switch interval, 5 ms, so within 15 ms of the call's
   start and end), never in its interior: 0 interior stamps. Released, it
   runs throughout, slowed by the load but present. The check asks for
   stamps in at least a fifth of the interior's 10 ms bins: loose for any
   load (the call and the stamping share whatever CPU the session has),
   impossible with a held GIL."""
import re
import statistics
import sys
import threading
import time

import vpr
from conftest import image

CALLS = 6
ROUNDS = 3
EDGE = 0.015
BIN = 0.010


def timed(threads, orb, img):
    barrier = threading.Barrier(threads + 1)

    def work():
        barrier.wait()
        for _ in range(CALLS):
            orb.detectAndCompute(img, None)

    pool = [threading.Thread(target=work) for _ in range(threads)]
    for t in pool:
        t.start()
    barrier.wait()
    start = time.perf_counter()
    for t in pool:
        t.join()
    return time.perf_counter() - start


def test_two_threads_over_one_thread_is_reported():
    img = image("basketball1")  # 640×480
    orb = vpr.ORB_create()
    vpr.setNumThreads(1)
    try:
        orb.detectAndCompute(img, None)
        ratios = [timed(2, orb, img) / timed(1, orb, img) for _ in range(ROUNDS)]
    finally:
        vpr.setNumThreads(-1)
    print(f"two threads / one thread, {CALLS} ORB calls each: median {statistics.median(ratios):.2f} "
          f"({', '.join(f'{r:.2f}' for r in ratios)})", file=sys.stderr)
    assert all(r > 0 for r in ratios)


def interior_share(call):
    """The share of the interior 10 ms bins of `call()`, run in a second
    thread, in which the main thread ran Python, and the call's duration."""
    span, stamps, ready = {}, [], threading.Event()

    def work():
        ready.wait()
        span["start"] = time.perf_counter()
        call()
        span["end"] = time.perf_counter()

    t = threading.Thread(target=work)
    t.start()
    ready.set()
    while t.is_alive():
        stamps.append(time.perf_counter())
    t.join()
    lo, hi = span["start"] + EDGE, span["end"] - EDGE
    duration = span["end"] - span["start"]
    assert hi - lo > 5 * BIN, f"the call lasted {duration:.3f} s, too short to tell"
    bins = int((hi - lo) / BIN)
    busy = {int((s - lo) / BIN) for s in stamps if lo <= s < lo + bins * BIN}
    return len(busy) / bins, duration


def test_python_runs_inside_a_detector_call():
    img = image("graf1")  # 800×640: one SIFT call lasts well over 100 ms
    sift = vpr.SIFT_create()
    vpr.setNumThreads(1)
    try:
        sift.detectAndCompute(img, None)  # warm-up
        share, duration = interior_share(lambda: sift.detectAndCompute(img, None))
    finally:
        vpr.setNumThreads(-1)
    print(f"main thread ran Python in {share:.0%} of a {duration:.3f} s SIFT call", file=sys.stderr)
    assert share >= 0.2, f"the main thread ran in only {share:.0%} of the call: the GIL is not released"


def test_the_measure_sees_a_held_gil():
    """The control: `re` matches in C holding the GIL, and the same measure
    finds the main thread idle (measured: 1 bin of 347)."""
    share, duration = interior_share(lambda: re.match(r"(a+)+$", "a" * 22 + "b"))
    print(f"held-GIL control: main thread ran in {share:.0%} of a {duration:.3f} s regex", file=sys.stderr)
    assert share < 0.2
