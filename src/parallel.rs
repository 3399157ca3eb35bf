//! Fork-join for the passes of a step, on rayon's pool.
//!
//! A pass over particles, pairs or force blocks is cut in halves that run side by side, down
//! to single units ([`split_reduce`]). The cuts depend on the units only, never on the thread
//! count or on which thread takes a half, so every sum is the same on any number of threads.
//!
//! The thread whose half ends first waits for the other half awake ([`join`]): it runs any work
//! it can steal and otherwise yields its core. `rayon::join` would let it fall asleep after 32
//! fruitless yields (about 8 µs here); the halves of a pass seldom end within that, and waking a
//! sleeping thread took tens of µs, once a pass, at each level of the cuts (settle-64000 on two
//! threads: 28 µs a step at the end of the pair pass alone).

use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};

/// `rayon::join(a, b)`, with the thread that finishes first kept awake until the other is done.
pub fn join<RA: Send, RB: Send>(a: impl FnOnce() -> RA + Send, b: impl FnOnce() -> RB + Send) -> (RA, RB) {
    let done = AtomicBool::new(false);
    rayon::join(
        || {
            let r = a();
            // b is stolen, or still queued here: then this runs it (rayon's join sees it done)
            while !done.load(Ordering::Acquire) {
                stay_awake();
            }
            r
        },
        || {
            let r = b();
            done.store(true, Ordering::Release);
            r
        },
    )
}

/// One round of waiting awake: run a piece of work stolen from the pool if there is one, else
/// give the core away for a moment (never sleeping until woken, as an idle rayon thread does).
pub fn stay_awake() {
    if rayon::yield_now() != Some(rayon::Yield::Executed) {
        std::thread::yield_now();
    }
}

/// Run `leaf(part, unit)` on every unit of `units` and merge the results pairwise: `split`
/// cuts a part covering a range of units into the part before a unit `mid` and the part from
/// it on, returning `(mid, before, after)`; halves run side by side with `parallel`, else one
/// after the other. The merges follow the cuts, the same for any thread count.
pub fn split_reduce<T: Send, R: Send>(
    part: T,
    units: Range<usize>,
    parallel: bool,
    split: &(impl Fn(T, Range<usize>) -> (usize, T, T) + Sync),
    leaf: &(impl Fn(T, usize) -> R + Sync),
    merge: &(impl Fn(R, R) -> R + Sync),
) -> R {
    if units.len() <= 1 {
        return leaf(part, units.start);
    }
    let (mid, a, b) = split(part, units.clone());
    let (left, right) = (units.start..mid, mid..units.end);
    let (ra, rb) = if parallel {
        join(|| split_reduce(a, left, true, split, leaf, merge), || split_reduce(b, right, true, split, leaf, merge))
    } else {
        (split_reduce(a, left, false, split, leaf, merge), split_reduce(b, right, false, split, leaf, merge))
    };
    merge(ra, rb)
}

/// `leaf(first, part)` on the parts of `chunk` elements of `xs` (`first` the index of the
/// part's first element), side by side with `parallel`, merged pairwise by [`split_reduce`].
pub fn chunks<T: Send, R: Send>(
    xs: &mut [T],
    chunk: usize,
    parallel: bool,
    leaf: &(impl Fn(usize, &mut [T]) -> R + Sync),
    merge: &(impl Fn(R, R) -> R + Sync),
) -> R {
    let units = xs.len().div_ceil(chunk);
    split_reduce(
        (0, xs),
        0..units,
        parallel,
        &|(first, s), r| {
            let mid = middle(r);
            let (a, b) = s.split_at_mut(mid * chunk - first);
            (mid, (first, a), (mid * chunk, b))
        },
        &|(first, s), _| leaf(first, s),
        merge,
    )
}

/// `leaf(range)` on the ranges of `chunk` indices of 0..n, side by side with `parallel`,
/// merged pairwise by [`split_reduce`] (a pass that only reads).
pub fn ranges<R: Send>(
    n: usize,
    chunk: usize,
    parallel: bool,
    leaf: &(impl Fn(Range<usize>) -> R + Sync),
    merge: &(impl Fn(R, R) -> R + Sync),
) -> R {
    let cut = |(), r: Range<usize>| (middle(r), (), ());
    split_reduce((), 0..n.div_ceil(chunk), parallel, &cut, &|(), u| leaf(u * chunk..(u * chunk + chunk).min(n)), merge)
}

/// Units `range` cut in the middle (for parts of equal units).
pub fn middle(range: Range<usize>) -> usize {
    range.start + range.len() / 2
}

/// Where to cut units `range` (two or more; `prefix[k]` the work before unit k) so that both
/// sides hold about half the work, each side at least one unit.
pub fn halve(prefix: &[u32], range: Range<usize>) -> usize {
    let at = |k: usize| prefix[k] as u64;
    let (lo, hi) = (range.start + 1, range.end - 1);
    let half = (at(range.start) + at(range.end)) / 2;
    let off = |k: usize| at(k).abs_diff(half);
    // the first cut with at least half the work before it, or the one before if that is closer
    let k = (lo + prefix[lo..=hi].partition_point(|&s| (s as u64) < half)).min(hi);
    if k > lo && off(k - 1) < off(k) { k - 1 } else { k }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_chunk_runs_once_on_one_or_two_threads() {
        let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        for parallel in [false, true] {
            let mut xs: Vec<u64> = (0..1000).collect();
            let leaf = |first: usize, s: &mut [u64]| {
                assert!(
                    first.is_multiple_of(64) && s.len() <= 64 && s[0] == first as u64,
                    "a chunk from its first element"
                );
                s.iter_mut().for_each(|x| *x += 1);
                s.iter().sum::<u64>()
            };
            let total = two.install(|| chunks(&mut xs, 64, parallel, &leaf, &|a, b| a + b));
            assert_eq!(total, (1..=1000).sum::<u64>());
            assert!(xs.iter().enumerate().all(|(i, &x)| x == i as u64 + 1), "each element once");
        }
        assert_eq!(chunks(&mut [0u8; 0], 64, false, &|_, s| s.len(), &|a, b| a + b), 0);
        // ranges of 0..1000: the same sum, each index once
        for parallel in [false, true] {
            let sum = two.install(|| ranges(1000, 64, parallel, &|r| r.sum::<usize>(), &|a, b| a + b));
            assert_eq!(sum, 999 * 1000 / 2);
        }
        assert_eq!(ranges(0, 64, true, &|r| r.len(), &|a, b| a + b), 0);
    }

    #[test]
    fn units_are_cut_where_the_work_halves() {
        // work per unit 10, 0, 0, 30, 5, 5: half of the 50 lies after unit 3
        let starts = [0, 10, 10, 10, 40, 45, 50];
        assert_eq!(halve(&starts, 0..6), 4);
        // each side keeps a unit, however the work lies
        assert_eq!(halve(&[0, 0, 100], 0..2), 1);
        assert_eq!(halve(&[0, 100, 100, 100], 0..3), 1);
        assert_eq!(halve(&[0, 0, 0, 100], 0..3), 2);
        // a sub-range: units 3..6 hold 30, 5, 5
        assert_eq!(halve(&starts, 3..6), 4);
    }

    #[test]
    fn a_join_returns_both_results_in_and_outside_a_pool() {
        let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        assert_eq!(two.install(|| join(|| 1, || 2)), (1, 2));
        assert_eq!(join(|| "a", || "b"), ("a", "b"));
        // the second half queued on a pool of one: the first's wait runs it
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        assert_eq!(one.install(|| join(|| 3, || 4)), (3, 4));
    }
}
