//! Fault injection on a datagram channel: loss, delay, jitter, corruption, duplication and
//! reordering, drawn from a seeded random generator so a run is repeatable.
//!
//! [`FaultSettings`] is the fault injection as a user writes it (probabilities, milliseconds,
//! windows in seconds after the release) with the one validation that `harpoon-emu`'s options,
//! the bench's `[unit.hil.emulator]` table and [`crate::emu::start`] share.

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

/// A fault setting out of its range: the field as the user wrote it, its value, and what is
/// accepted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} = {value}: {expected}")]
pub struct SettingError {
    /// The setting (`loss`, `jitter_ms`, `dropouts`, ...).
    pub field: &'static str,
    /// Its value as given.
    pub value: String,
    /// What the setting accepts.
    pub expected: &'static str,
}

/// Largest delay or jitter accepted (ms): a minute.
pub const MAX_DELAY_MS: f64 = 60_000.0;

/// Fault injection as a user sets it: probabilities per datagram, delays in milliseconds,
/// mocap and robot-link dropout windows `(start, end)` in seconds after the release.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FaultSettings {
    /// Probability that a datagram is lost, in [0, 1].
    pub loss: f64,
    /// Probability that a datagram is corrupted, in [0, 1].
    pub corrupt: f64,
    /// Probability that a datagram is delivered twice, in [0, 1].
    pub duplicate: f64,
    /// Probability that a datagram is delivered after the next one, in [0, 1].
    pub reorder: f64,
    /// Fixed extra delay (ms), in [0, [`MAX_DELAY_MS`]].
    pub delay_ms: f64,
    /// Uniform random extra delay up to this (ms), in [0, [`MAX_DELAY_MS`]].
    pub jitter_ms: f64,
    /// Mocap dropout windows: no frames sent.
    pub dropouts: Vec<(f64, f64)>,
    /// Robot-link dropout windows: commands not received, status not sent (a radio link lost).
    pub link_dropouts: Vec<(f64, f64)>,
}

/// `p` is a probability in [0, 1].
pub fn check_probability(field: &'static str, p: f64) -> Result<f64, SettingError> {
    if (0.0..=1.0).contains(&p) {
        Ok(p)
    } else {
        Err(SettingError {
            field,
            value: p.to_string(),
            expected: "must be a probability in [0, 1] (per datagram)",
        })
    }
}

/// `ms` is a delay in [0, [`MAX_DELAY_MS`]] milliseconds; returned as a duration.
pub fn check_delay_ms(field: &'static str, ms: f64) -> Result<Duration, SettingError> {
    if (0.0..=MAX_DELAY_MS).contains(&ms) {
        Ok(Duration::from_secs_f64(ms / 1e3))
    } else {
        Err(SettingError {
            field,
            value: ms.to_string(),
            expected: "must be a delay in [0, 60000] ms",
        })
    }
}

/// Each window `(start, end)` has `0 <= start < end`, both finite (s after the release).
pub fn check_windows(field: &'static str, windows: &[(f64, f64)]) -> Result<(), SettingError> {
    for &(a, b) in windows {
        if !(a.is_finite() && b.is_finite() && a >= 0.0 && b > a) {
            return Err(SettingError {
                field,
                value: format!("[{a}, {b}]"),
                expected: "a window [start, end] needs 0 <= start < end (s after the release)",
            });
        }
    }
    Ok(())
}

impl FaultSettings {
    /// Checks every setting; the error names the first bad one with its value.
    pub fn validate(&self) -> Result<(), SettingError> {
        self.faults().map(drop)
    }

    /// The checked per-channel faults (the windows are checked too; they are not channel
    /// faults).
    pub fn faults(&self) -> Result<Faults, SettingError> {
        let f = Faults {
            loss: check_probability("loss", self.loss)?,
            corrupt: check_probability("corrupt", self.corrupt)?,
            duplicate: check_probability("duplicate", self.duplicate)?,
            reorder: check_probability("reorder", self.reorder)?,
            delay: check_delay_ms("delay_ms", self.delay_ms)?,
            jitter: check_delay_ms("jitter_ms", self.jitter_ms)?,
        };
        check_windows("dropouts", &self.dropouts)?;
        check_windows("link_dropouts", &self.link_dropouts)?;
        Ok(f)
    }
}

impl Faults {
    /// Checks the probabilities (in [0, 1]) and the delays (at most [`MAX_DELAY_MS`]).
    pub fn validate(&self) -> Result<(), SettingError> {
        check_probability("loss", self.loss)?;
        check_probability("corrupt", self.corrupt)?;
        check_probability("duplicate", self.duplicate)?;
        check_probability("reorder", self.reorder)?;
        check_delay_ms("delay_ms", self.delay.as_secs_f64() * 1e3)?;
        check_delay_ms("jitter_ms", self.jitter.as_secs_f64() * 1e3)?;
        Ok(())
    }
}

/// What the fault channel did (counts of datagrams).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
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

    #[test]
    fn settings_out_of_range_name_the_field_and_value() {
        let ok = FaultSettings {
            loss: 0.1,
            jitter_ms: 5.0,
            dropouts: vec![(0.1, 0.2)],
            ..FaultSettings::default()
        };
        assert_eq!(ok.faults().unwrap().jitter, Duration::from_millis(5));
        let cases = [
            (
                FaultSettings {
                    loss: 1.5,
                    ..FaultSettings::default()
                },
                "loss = 1.5: must be a probability in [0, 1]",
            ),
            (
                FaultSettings {
                    corrupt: f64::NAN,
                    ..FaultSettings::default()
                },
                "corrupt = NaN",
            ),
            (
                FaultSettings {
                    jitter_ms: -3.0,
                    ..FaultSettings::default()
                },
                "jitter_ms = -3: must be a delay in [0, 60000] ms",
            ),
            (
                FaultSettings {
                    delay_ms: f64::INFINITY,
                    ..FaultSettings::default()
                },
                "delay_ms = inf",
            ),
            (
                FaultSettings {
                    dropouts: vec![(0.1, 0.2), (0.25, 0.2)],
                    ..FaultSettings::default()
                },
                "dropouts = [0.25, 0.2]: a window [start, end] needs 0 <= start < end",
            ),
            (
                FaultSettings {
                    link_dropouts: vec![(-1.0, 0.2)],
                    ..FaultSettings::default()
                },
                "link_dropouts = [-1, 0.2]",
            ),
        ];
        for (s, want) in cases {
            let e = s.validate().unwrap_err().to_string();
            assert!(e.starts_with(want), "{e:?} does not start with {want:?}");
        }
        let bad = Faults {
            reorder: 2.0,
            ..Faults::NONE
        };
        assert_eq!(bad.validate().unwrap_err().field, "reorder");
    }
}
