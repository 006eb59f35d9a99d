//! Timing statistics: samples in microseconds, summarised as percentiles.

use std::time::Duration;

/// A percentile summary of a series of durations (µs).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Summary {
    /// Number of samples.
    pub count: usize,
    /// Median (µs).
    pub p50_us: f64,
    /// 99th percentile (µs).
    pub p99_us: f64,
    /// Largest sample (µs).
    pub max_us: f64,
    /// Mean (µs).
    pub mean_us: f64,
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "n={} p50={:.1}us p99={:.1}us max={:.1}us mean={:.1}us",
            self.count, self.p50_us, self.p99_us, self.max_us, self.mean_us
        )
    }
}

/// A growable series of duration samples (preallocated so recording does not allocate in the
/// loop until the capacity is exceeded).
#[derive(Debug, Clone, Default)]
pub struct Series {
    samples: Vec<f64>,
}

impl Series {
    /// A series with room for `capacity` samples.
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            samples: Vec::with_capacity(capacity),
        }
    }

    /// Adds a sample.
    pub fn push(&mut self, d: Duration) {
        self.samples.push(d.as_secs_f64() * 1e6);
    }

    /// Adds a sample in microseconds.
    pub fn push_us(&mut self, us: f64) {
        self.samples.push(us);
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The samples (µs).
    pub fn samples(&self) -> &[f64] {
        &self.samples
    }

    /// Percentiles (nearest rank) of the samples so far.
    pub fn summary(&self) -> Summary {
        if self.samples.is_empty() {
            return Summary::default();
        }
        let mut s = self.samples.clone();
        s.sort_by(|a, b| a.total_cmp(b));
        let rank = |p: f64| s[((p * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1];
        Summary {
            count: s.len(),
            p50_us: rank(0.50),
            p99_us: rank(0.99),
            max_us: s[s.len() - 1],
            mean_us: s.iter().sum::<f64>() / s.len() as f64,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_by_nearest_rank() {
        let mut s = Series::with_capacity(100);
        for i in 1..=100 {
            s.push_us(i as f64);
        }
        let m = s.summary();
        assert_eq!(
            (m.p50_us, m.p99_us, m.max_us, m.count),
            (50.0, 99.0, 100.0, 100)
        );
        assert_eq!(Series::default().summary().count, 0);
    }
}
