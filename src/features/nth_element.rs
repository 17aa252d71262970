//! `std::nth_element` and `std::partition` exactly as GNU libstdc++
//! performs them, so that `KeyPointsFilter::retainBest` leaves keypoints in
//! the same order as OpenCV's Linux builds (the wheels are built with GCC).
//!
//! # Algorithm (libstdc++ `bits/stl_algo.h`, `bits/stl_heap.h`)
//! - `nth_element` is introselect: while more than 3 elements remain, move
//!   the median of (second, middle, last) to the front, Hoare-partition the
//!   rest around it without bounds checks (`__unguarded_partition`) and keep
//!   the side holding `nth`; after `2·⌊log₂ n⌋` rounds fall back to a heap
//!   selection; finish with an insertion sort.
//! - `partition` (bidirectional form) swaps the first element failing the
//!   predicate with the last element satisfying it, from both ends.
//!
//! Only the order of equal-or-unordered elements depends on these details;
//! the values kept by `retainBest` do not. Described from the published
//! algorithm; no library code is copied.

/// `std::nth_element(v.begin(), v.begin() + nth, v.end(), less)`.
pub(crate) fn nth_element<T: Copy>(v: &mut [T], nth: usize, less: &impl Fn(&T, &T) -> bool) {
    if v.is_empty() || nth >= v.len() {
        return;
    }
    let depth = 2 * (usize::BITS - 1 - v.len().leading_zeros()) as usize;
    introselect(v, nth, depth, less);
}

fn introselect<T: Copy>(v: &mut [T], nth: usize, mut depth: usize, less: &impl Fn(&T, &T) -> bool) {
    let (mut first, mut last) = (0usize, v.len());
    while last - first > 3 {
        if depth == 0 {
            heap_select(&mut v[first..last], nth - first + 1, less);
            v.swap(first, nth);
            return;
        }
        depth -= 1;
        let cut = partition_pivot(&mut v[first..last], less) + first;
        if cut <= nth {
            first = cut;
        } else {
            last = cut;
        }
    }
    insertion_sort(&mut v[first..last], less);
}

/// `__unguarded_partition_pivot`: the index of the first element of the
/// right part.
fn partition_pivot<T: Copy>(v: &mut [T], less: &impl Fn(&T, &T) -> bool) -> usize {
    let n = v.len();
    move_median_to_first(v, 1, n / 2, n - 1, less);
    // `__unguarded_partition(first + 1, last, first)`.
    let (mut lo, mut hi) = (1usize, n);
    loop {
        while less(&v[lo], &v[0]) {
            lo += 1;
        }
        hi -= 1;
        while less(&v[0], &v[hi]) {
            hi -= 1;
        }
        if lo >= hi {
            return lo;
        }
        v.swap(lo, hi);
        lo += 1;
    }
}

/// `__move_median_to_first(result = 0, a, b, c)`.
fn move_median_to_first<T: Copy>(
    v: &mut [T],
    a: usize,
    b: usize,
    c: usize,
    less: &impl Fn(&T, &T) -> bool,
) {
    let m = if less(&v[a], &v[b]) {
        if less(&v[b], &v[c]) {
            b
        } else if less(&v[a], &v[c]) {
            c
        } else {
            a
        }
    } else if less(&v[a], &v[c]) {
        a
    } else if less(&v[b], &v[c]) {
        c
    } else {
        b
    };
    v.swap(0, m);
}

/// `__insertion_sort`.
fn insertion_sort<T: Copy>(v: &mut [T], less: &impl Fn(&T, &T) -> bool) {
    for i in 1..v.len() {
        let val = v[i];
        if less(&val, &v[0]) {
            v.copy_within(0..i, 1);
            v[0] = val;
        } else {
            let mut j = i;
            while less(&val, &v[j - 1]) {
                v[j] = v[j - 1];
                j -= 1;
            }
            v[j] = val;
        }
    }
}

/// `__heap_select(first, first + middle, last)`.
fn heap_select<T: Copy>(v: &mut [T], middle: usize, less: &impl Fn(&T, &T) -> bool) {
    make_heap(&mut v[..middle], less);
    for i in middle..v.len() {
        if less(&v[i], &v[0]) {
            // `__pop_heap(first, middle, i)`.
            let value = v[i];
            v[i] = v[0];
            adjust_heap(&mut v[..middle], 0, value, less);
        }
    }
}

/// `__make_heap`.
fn make_heap<T: Copy>(v: &mut [T], less: &impl Fn(&T, &T) -> bool) {
    let len = v.len();
    if len < 2 {
        return;
    }
    let mut parent = (len - 2) / 2;
    loop {
        let value = v[parent];
        adjust_heap(v, parent, value, less);
        if parent == 0 {
            return;
        }
        parent -= 1;
    }
}

/// `__adjust_heap(first, hole, len = v.len(), value)` followed by `__push_heap`.
fn adjust_heap<T: Copy>(v: &mut [T], mut hole: usize, value: T, less: &impl Fn(&T, &T) -> bool) {
    let len = v.len();
    let top = hole;
    let mut child = hole;
    while child < (len - 1) / 2 {
        child = 2 * (child + 1);
        if less(&v[child], &v[child - 1]) {
            child -= 1;
        }
        v[hole] = v[child];
        hole = child;
    }
    if len.is_multiple_of(2) && child == (len - 2) / 2 {
        child = 2 * (child + 1);
        v[hole] = v[child - 1];
        hole = child - 1;
    }
    // `__push_heap(first, hole, top, value)`.
    while hole > top {
        let parent = (hole - 1) / 2;
        if !less(&v[parent], &value) {
            break;
        }
        v[hole] = v[parent];
        hole = parent;
    }
    v[hole] = value;
}

/// `std::partition(v.begin(), v.end(), pred)` (bidirectional form); returns
/// the number of elements satisfying `pred`, which come first.
pub(crate) fn partition<T: Copy>(v: &mut [T], pred: impl Fn(&T) -> bool) -> usize {
    let (mut first, mut last) = (0usize, v.len());
    loop {
        loop {
            if first == last {
                return first;
            }
            if pred(&v[first]) {
                first += 1;
            } else {
                break;
            }
        }
        last -= 1;
        loop {
            if first == last {
                return first;
            }
            if !pred(&v[last]) {
                last -= 1;
            } else {
                break;
            }
        }
        v.swap(first, last);
        first += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn nth_element_postconditions(mut v in proptest::collection::vec(0u8..30, 1..200), k in 0usize..200) {
            let k = k % v.len();
            let mut sorted = v.clone();
            sorted.sort_unstable();
            let less = |a: &u8, b: &u8| a < b;
            nth_element(&mut v, k, &less);
            prop_assert_eq!(v[k], sorted[k]);
            prop_assert!(v[..k].iter().all(|&x| x <= v[k]));
            prop_assert!(v[k + 1..].iter().all(|&x| x >= v[k]));
        }

        #[test]
        fn heap_select_keeps_the_smallest(mut v in proptest::collection::vec(0u8..30, 2..100), m in 1usize..100) {
            let m = 1 + m % (v.len() - 1);
            let mut sorted = v.clone();
            sorted.sort_unstable();
            heap_select(&mut v, m, &|a: &u8, b: &u8| a < b);
            let mut head = v[..m].to_vec();
            head.sort_unstable();
            prop_assert_eq!(head, sorted[..m].to_vec());
        }

        #[test]
        fn partition_splits(mut v in proptest::collection::vec(0u8..10, 0..100)) {
            let n = partition(&mut v, |&x| x >= 5);
            prop_assert!(v[..n].iter().all(|&x| x >= 5) && v[n..].iter().all(|&x| x < 5));
        }
    }
}
