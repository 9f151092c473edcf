//! A fixed-rate schedule with absolute deadlines: tick `k` is at `start + k · period`,
//! computed from the start every time, so the rate never drifts whatever each cycle takes.

use std::time::{Duration, Instant};

/// Ticks at a fixed period from a start instant.
#[derive(Clone, Debug)]
pub struct Ticker {
    start: Instant,
    period_ns: u64,
    k: u64,
    spin: Duration,
}

impl Ticker {
    /// A schedule whose first tick is now; waits sleep until `spin` before each tick and
    /// spin the rest of the way (sleeps wake late by tens of microseconds).
    pub fn new(period: Duration, spin: Duration) -> Self {
        Self::starting_at(Instant::now(), period, spin)
    }

    /// A schedule whose first tick is `start`.
    pub fn starting_at(start: Instant, period: Duration, spin: Duration) -> Self {
        Self {
            start,
            period_ns: (period.as_nanos() as u64).max(1),
            k: 0,
            spin,
        }
    }

    /// The first tick.
    pub fn start(&self) -> Instant {
        self.start
    }

    /// The period.
    pub fn period(&self) -> Duration {
        Duration::from_nanos(self.period_ns)
    }

    /// The index of the current tick.
    pub fn index(&self) -> u64 {
        self.k
    }

    /// Tick `k`'s instant.
    pub fn at(&self, k: u64) -> Instant {
        self.start + Duration::from_nanos(self.period_ns.saturating_mul(k))
    }

    /// The current tick's instant.
    pub fn tick(&self) -> Instant {
        self.at(self.k)
    }

    /// The current tick's deadline: the next tick.
    pub fn deadline(&self) -> Instant {
        self.at(self.k + 1)
    }

    /// Sleeps, then spins, until the current tick; returns the instant it woke at (at or
    /// after the tick).
    pub fn wait(&self) -> Instant {
        let tick = self.tick();
        let now = Instant::now();
        if let Some(d) = tick.checked_duration_since(now + self.spin)
            && !d.is_zero()
        {
            std::thread::sleep(d);
        }
        loop {
            let now = Instant::now();
            if now >= tick {
                return now;
            }
            std::hint::spin_loop();
        }
    }

    /// Moves to the next tick, given the time `now` the cycle ended. A cycle that ended
    /// late runs the next tick at once; if that tick's own deadline has passed too, the
    /// ticks missed are skipped (the schedule keeps its phase) and their number returned.
    pub fn advance(&mut self, now: Instant) -> u64 {
        self.k += 1;
        if self.deadline() <= now {
            let behind = now.duration_since(self.start).as_nanos() as u64 / self.period_ns;
            let skipped = behind.saturating_sub(self.k);
            self.k = behind;
            return skipped;
        }
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_absolute_and_skips_keep_the_phase() {
        let start = Instant::now();
        let p = Duration::from_millis(10);
        let mut t = Ticker::starting_at(start, p, Duration::ZERO);
        assert_eq!(t.tick(), start);
        assert_eq!(t.deadline(), start + p);
        // a cycle ending in time: the next tick
        assert_eq!(t.advance(start + Duration::from_millis(3)), 0);
        assert_eq!(t.tick(), start + p);
        // ending late, within the next period: run it at once
        assert_eq!(t.advance(start + Duration::from_millis(25)), 0);
        assert_eq!(t.index(), 2);
        // ending far late: skip to the tick whose period holds `now`
        assert_eq!(t.advance(start + Duration::from_millis(57)), 2);
        assert_eq!(t.index(), 5);
        assert_eq!(t.tick(), start + 5 * p);
    }

    #[test]
    fn waits_until_the_tick() {
        let t = Ticker::new(Duration::from_millis(2), Duration::from_micros(200));
        let mut t2 = t.clone();
        t2.advance(t.start());
        let woke = t2.wait();
        assert!(woke >= t2.tick());
    }
}
