//! A fixed-size log-linear histogram of durations in nanoseconds (no heap): exact below
//! 128 ns, then 64 buckets per power of two, so a percentile is within 1/64 (1.6 %) of the
//! true one, reported from above (the bucket's upper edge, never above the maximum).

const SUB: u64 = 64;
const LINEAR: usize = 2 * SUB as usize;
/// Buckets: 128 exact ones, then 64 for each power of two from 2^7 to 2^63.
pub const BUCKETS: usize = LINEAR + (63 - 7 + 1) * SUB as usize;

/// Percentiles, maximum and mean of the recorded values (ns).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    /// Values recorded.
    pub count: u64,
    /// Median (ns).
    pub p50: u64,
    /// 99th percentile (ns).
    pub p99: u64,
    /// 99.9th percentile (ns).
    pub p999: u64,
    /// Largest (ns).
    pub max: u64,
    /// Mean (ns).
    pub mean: f64,
}

/// Counts of values by bucket.
#[derive(Clone)]
pub struct Histogram {
    counts: [u64; BUCKETS],
    count: u64,
    max: u64,
    sum: u128,
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

fn index(v: u64) -> usize {
    if v < LINEAR as u64 {
        return v as usize;
    }
    let e = 63 - v.leading_zeros() as usize; // ≥ 7
    let sub = (v >> (e - 6)) as usize - SUB as usize;
    LINEAR + (e - 7) * SUB as usize + sub
}

/// The largest value of bucket `i`.
fn upper(i: usize) -> u64 {
    if i < LINEAR {
        return i as u64;
    }
    let e = 7 + (i - LINEAR) / SUB as usize;
    let sub = ((i - LINEAR) % SUB as usize) as u64;
    let low = (SUB + sub) << (e - 6);
    low.saturating_add((1u64 << (e - 6)) - 1)
}

impl Histogram {
    /// An empty histogram.
    pub const fn new() -> Self {
        Self {
            counts: [0; BUCKETS],
            count: 0,
            max: 0,
            sum: 0,
        }
    }

    /// Records one value (ns).
    pub fn record(&mut self, ns: u64) {
        let i = index(ns);
        if let Some(c) = self.counts.get_mut(i) {
            *c += 1;
        }
        self.count += 1;
        self.max = self.max.max(ns);
        self.sum += u128::from(ns);
    }

    /// Forgets every value. Writes every bucket, so a freshly zero-allocated histogram
    /// cleared at start-up has its pages resident before the loop runs.
    pub fn clear(&mut self) {
        for c in self.counts.iter_mut() {
            // volatile: the allocator's zeroed pages must really be touched
            // SAFETY: `c` is a valid, aligned, exclusive reference.
            unsafe { core::ptr::write_volatile(c, 0) };
        }
        self.count = 0;
        self.max = 0;
        self.sum = 0;
    }

    /// The number of values.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The value below or at which a fraction `p` of the values lie (0 if empty).
    pub fn percentile(&self, p: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let rank = ((p.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).clamp(1, self.count);
        let mut seen = 0;
        for (i, c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return upper(i).min(self.max);
            }
        }
        self.max
    }

    /// Its statistics.
    pub fn stats(&self) -> Stats {
        Stats {
            count: self.count,
            p50: self.percentile(0.5),
            p99: self.percentile(0.99),
            p999: self.percentile(0.999),
            max: self.max,
            mean: if self.count == 0 {
                0.0
            } else {
                self.sum as f64 / self.count as f64
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn buckets_tile_the_range() {
        assert_eq!(index(0), 0);
        assert_eq!(index(127), 127);
        assert_eq!(index(128), 128);
        assert_eq!(index(u64::MAX), BUCKETS - 1);
        assert_eq!(upper(BUCKETS - 1), u64::MAX);
        for i in 1..BUCKETS {
            assert_eq!(index(upper(i - 1) + 1), i, "bucket {i}");
            assert_eq!(index(upper(i)), i);
        }
    }

    #[test]
    fn percentiles_of_a_known_set() {
        let mut h = Histogram::new();
        for v in 1..=1000u64 {
            h.record(v * 1000);
        }
        let s = h.stats();
        assert_eq!(s.count, 1000);
        assert_eq!(s.max, 1_000_000);
        for (got, want) in [(s.p50, 500_000.0), (s.p99, 990_000.0), (s.p999, 999_000.0)] {
            assert!(got as f64 >= want && got as f64 <= want * (1.0 + 1.0 / 64.0));
        }
        assert!((s.mean - 500_500.0).abs() < 1e-6);
        h.clear();
        assert_eq!(h.stats(), Stats::default());
    }

    proptest! {
        #[test]
        fn a_percentile_is_within_one_sixty_fourth_above(
            values in proptest::collection::vec(0u64..10_000_000_000, 1..300),
            p in 0.0f64..1.0,
        ) {
            let mut h = Histogram::new();
            for v in &values {
                h.record(*v);
            }
            let mut sorted = values.clone();
            sorted.sort_unstable();
            let rank = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
            let exact = sorted[rank - 1];
            let got = h.percentile(p);
            prop_assert!(got >= exact);
            prop_assert!(got as f64 <= exact as f64 * (1.0 + 1.0 / 64.0) + 1.0);
        }
    }
}
