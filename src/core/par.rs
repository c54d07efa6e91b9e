//! Explicit parallelism and deterministic reductions.
//!
//! rayon's float `sum`/`reduce` depend on how work stealing splits the input, so results would change with the
//! thread count. Everything that must be bit-identical reduces fixed-size chunks in parallel and combines the
//! partial results serially, in chunk order.
use rayon::prelude::*;

/// Fixed chunk length for ordered reductions; independent of the thread count by design.
pub const REDUCE_CHUNK: usize = 1024;

/// Sum of `f(i)` over `0..n`, bit-identical for any thread count.
pub fn ordered_sum<F>(n: usize, f: F) -> f64
where
    F: Fn(usize) -> f64 + Sync,
{
    let chunks = n.div_ceil(REDUCE_CHUNK);
    let partial: Vec<f64> = (0..chunks)
        .into_par_iter()
        .map(|c| {
            let lo = c * REDUCE_CHUNK;
            let hi = (lo + REDUCE_CHUNK).min(n);
            (lo..hi).map(&f).sum::<f64>()
        })
        .collect();
    partial.into_iter().sum()
}

/// Builds a rayon pool with exactly `threads` workers (0 = rayon's default).
pub fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool builds")
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn ordered_sum_identical_across_thread_counts() {
        let f = |i: usize| ((i as f64) * 0.37).sin() * 1e-3 + 1.0 / (1.0 + i as f64);
        let a = pool(1).install(|| ordered_sum(100_003, f));
        let b = pool(2).install(|| ordered_sum(100_003, f));
        let c = pool(3).install(|| ordered_sum(100_003, f));
        assert_eq!(a.to_bits(), b.to_bits());
        assert_eq!(a.to_bits(), c.to_bits());
    }
}
