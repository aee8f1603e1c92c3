//! Chunked data parallelism on scoped threads: registration's loops are maps over point indices whose
//! results are summed (normal equations, counts) or written per point (covariances).
//!
//! `std::thread::scope` rather than rayon: the loops are few and flat, the thread count is the caller's
//! (`--threads N`), and one thread runs inline with no spawn at all, which is what the benchmark measures.

use std::ops::Range;

/// The contiguous chunk bounds splitting `0..n` into `parts` nearly equal ranges.
fn chunks(n: usize, parts: usize) -> impl Iterator<Item = Range<usize>> {
    let parts = parts.clamp(1, n.max(1));
    (0..parts).map(move |i| (i * n / parts)..((i + 1) * n / parts))
}

/// `map` over chunks of `0..n` on `threads` threads (inline for one), then folds the partial results
/// with `merge` in chunk order, so the sum is the same for the same thread count.
pub fn map_reduce<T, M, R>(n: usize, threads: usize, map: M, merge: R) -> T
where
    T: Send,
    M: Fn(Range<usize>) -> T + Sync,
    R: Fn(T, T) -> T,
{
    if threads <= 1 || n < 2 * threads {
        return map(0..n);
    }
    let partials: Vec<T> = std::thread::scope(|s| {
        let handles: Vec<_> = chunks(n, threads)
            .map(|range| {
                let map = &map;
                s.spawn(move || map(range))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| match h.join() {
                Ok(t) => t,
                Err(panic) => std::panic::resume_unwind(panic),
            })
            .collect()
    });
    let mut partials = partials.into_iter();
    let first = match partials.next() {
        Some(first) => first,
        None => map(0..0),
    };
    partials.fold(first, merge)
}

/// `f(i)` for every `i` in `0..n`, on `threads` threads, in index order.
pub fn map_indices<T, F>(n: usize, threads: usize, f: F) -> Vec<T>
where
    T: Send,
    F: Fn(usize, &mut Vec<usize>) -> T + Sync,
{
    map_reduce(
        n,
        threads,
        |range| {
            let mut scratch = Vec::new();
            range.map(|i| f(i, &mut scratch)).collect::<Vec<T>>()
        },
        |mut a, b| {
            a.extend(b);
            a
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_cover_the_range_once_and_threads_agree() {
        for (n, parts) in [(10, 3), (7, 7), (1, 4), (0, 2), (1000, 2)] {
            let covered: Vec<usize> = chunks(n, parts).flatten().collect();
            assert_eq!(covered, (0..n).collect::<Vec<_>>(), "n {n} parts {parts}");
        }
        let sum = |threads| map_reduce(1000, threads, |r| r.sum::<usize>(), |a, b| a + b);
        assert_eq!(sum(1), 499_500);
        assert_eq!(sum(3), 499_500);
        let squares = map_indices(100, 4, |i, _| i * i);
        assert_eq!(squares, (0..100).map(|i| i * i).collect::<Vec<_>>());
    }
}
