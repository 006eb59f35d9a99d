//! Fault injection on a datagram channel: loss, delay, jitter, corruption, duplication and
//! reordering, drawn from a seeded random generator so a run is repeatable.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// Faults applied to one direction of one channel. Probabilities are per datagram, in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Faults {
    /// Probability that a datagram is dropped.
    pub loss: f64,
    /// Probability that one byte of a datagram is flipped (robot link: caught by the CRC).
    pub corrupt: f64,
    /// Probability that a datagram is delivered twice.
    pub duplicate: f64,
    /// Probability that a datagram is held back and delivered after the next one.
    pub reorder: f64,
    /// Fixed extra delay.
    pub delay: Duration,
    /// Uniform random extra delay in [0, jitter].
    pub jitter: Duration,
}

impl Faults {
    /// No faults.
    pub const NONE: Faults = Faults {
        loss: 0.0,
        corrupt: 0.0,
        duplicate: 0.0,
        reorder: 0.0,
        delay: Duration::ZERO,
        jitter: Duration::ZERO,
    };

    /// Whether any fault is configured.
    pub fn is_none(&self) -> bool {
        *self == Self::NONE
    }
}

/// What the fault channel did (counts of datagrams).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FaultCounts {
    /// Datagrams offered.
    pub offered: u64,
    /// Dropped.
    pub lost: u64,
    /// Corrupted (still delivered).
    pub corrupted: u64,
    /// Extra copies delivered.
    pub duplicated: u64,
    /// Held back behind a later datagram.
    pub reordered: u64,
}

/// A datagram channel that applies [`Faults`]; datagrams come out of [`FaultChannel::pop_due`]
/// when their delivery time has come.
#[derive(Debug)]
pub struct FaultChannel {
    faults: Faults,
    rng: ChaCha8Rng,
    queue: VecDeque<(Instant, Vec<u8>)>,
    held: Option<Vec<u8>>,
    counts: FaultCounts,
}

impl FaultChannel {
    /// A channel with these faults and random seed.
    pub fn new(faults: Faults, seed: u64) -> Self {
        Self {
            faults,
            rng: ChaCha8Rng::seed_from_u64(seed),
            queue: VecDeque::new(),
            held: None,
            counts: FaultCounts::default(),
        }
    }

    /// Counts so far.
    pub fn counts(&self) -> FaultCounts {
        self.counts
    }

    fn delivery_time(&mut self, now: Instant) -> Instant {
        let mut t = now + self.faults.delay;
        if !self.faults.jitter.is_zero() {
            let j = self.rng.gen_range(0.0..=self.faults.jitter.as_secs_f64());
            t += Duration::from_secs_f64(j);
        }
        t
    }

    fn enqueue(&mut self, at: Instant, d: Vec<u8>) {
        // Keep the queue sorted by delivery time (jitter may reorder, as a real network does).
        let i = self.queue.partition_point(|(t, _)| *t <= at);
        self.queue.insert(i, (at, d));
    }

    /// Offers a datagram at time `now`.
    pub fn push(&mut self, datagram: &[u8], now: Instant) {
        self.counts.offered += 1;
        let f = self.faults;
        if f.is_none() {
            self.queue.push_back((now, datagram.to_vec()));
            return;
        }
        if f.loss > 0.0 && self.rng.gen_bool(f.loss.clamp(0.0, 1.0)) {
            self.counts.lost += 1;
            return;
        }
        let mut d = datagram.to_vec();
        if f.corrupt > 0.0 && !d.is_empty() && self.rng.gen_bool(f.corrupt.clamp(0.0, 1.0)) {
            let i = self.rng.gen_range(0..d.len());
            let bit = self.rng.gen_range(0..8);
            d[i] ^= 1 << bit;
            self.counts.corrupted += 1;
        }
        if self.held.is_none() && f.reorder > 0.0 && self.rng.gen_bool(f.reorder.clamp(0.0, 1.0)) {
            self.counts.reordered += 1;
            self.held = Some(d);
            return;
        }
        let copies = if f.duplicate > 0.0 && self.rng.gen_bool(f.duplicate.clamp(0.0, 1.0)) {
            self.counts.duplicated += 1;
            2
        } else {
            1
        };
        let at = self.delivery_time(now);
        for _ in 0..copies {
            self.enqueue(at, d.clone());
        }
        if let Some(h) = self.held.take() {
            self.enqueue(at, h);
        }
    }

    /// The next datagram due at `now`, if any.
    pub fn pop_due(&mut self, now: Instant) -> Option<Vec<u8>> {
        if self.queue.front().is_some_and(|(t, _)| *t <= now) {
            self.queue.pop_front().map(|(_, d)| d)
        } else {
            None
        }
    }

    /// When the next queued datagram is due.
    pub fn next_due(&self) -> Option<Instant> {
        self.queue.front().map(|(t, _)| *t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_faults_passes_everything_in_order() {
        let mut c = FaultChannel::new(Faults::NONE, 1);
        let now = Instant::now();
        for i in 0..10u8 {
            c.push(&[i], now);
        }
        let out: Vec<u8> = std::iter::from_fn(|| c.pop_due(now))
            .map(|d| d[0])
            .collect();
        assert_eq!(out, (0..10).collect::<Vec<_>>());
    }

    #[test]
    fn loss_rate_is_about_right_and_reorder_swaps() {
        let mut c = FaultChannel::new(
            Faults {
                loss: 0.1,
                ..Faults::NONE
            },
            7,
        );
        let now = Instant::now();
        for _ in 0..10_000 {
            c.push(&[0], now);
        }
        let lost = c.counts().lost;
        assert!((800..1200).contains(&lost), "lost {lost}");

        let mut r = FaultChannel::new(
            Faults {
                reorder: 1.0,
                ..Faults::NONE
            },
            3,
        );
        r.push(&[1], now);
        r.push(&[2], now);
        assert_eq!(r.pop_due(now), Some(vec![2]));
        assert_eq!(r.pop_due(now), Some(vec![1]));
    }
}
