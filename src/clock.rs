//! Time sources: a simulated clock for lockstep runs and tests, a monotonic system clock for live
//! runs. Times are seconds since the run started (DESIGN §4). No global state: every component that
//! needs time is handed a clock.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// A source of "seconds since the run started".
pub trait Clock: Send + Sync {
    fn now_s(&self) -> f64;
}

/// A simulated clock: a cheaply clonable handle to one shared time value. All clones see the same
/// time; the lockstep loop (or a test) moves it with [`SimClock::set`] / [`SimClock::advance`], so
/// nothing ever sleeps for real time.
///
/// The time is stored as the bits of an `f64` in an atomic so readers on other threads never block.
#[derive(Debug, Clone, Default)]
pub struct SimClock {
    bits: Arc<AtomicU64>,
}

impl SimClock {
    /// A clock at `t_s` seconds.
    pub fn new(t_s: f64) -> Self {
        Self { bits: Arc::new(AtomicU64::new(t_s.to_bits())) }
    }

    /// Sets the time (the lockstep loop owns this; going backwards is allowed but unusual).
    pub fn set(&self, t_s: f64) {
        self.bits.store(t_s.to_bits(), Ordering::Release);
    }

    /// Moves the time forward by `dt_s` seconds and returns the new time.
    pub fn advance(&self, dt_s: f64) -> f64 {
        // Single writer in practice; a CAS loop keeps concurrent advances correct anyway.
        let mut cur = self.bits.load(Ordering::Acquire);
        loop {
            let next = (f64::from_bits(cur) + dt_s).to_bits();
            match self.bits.compare_exchange_weak(cur, next, Ordering::AcqRel, Ordering::Acquire) {
                Ok(_) => return f64::from_bits(next),
                Err(actual) => cur = actual,
            }
        }
    }
}

impl Clock for SimClock {
    fn now_s(&self) -> f64 {
        f64::from_bits(self.bits.load(Ordering::Acquire))
    }
}

/// Wall-clock time for live runs: monotonic seconds since this clock was constructed.
#[derive(Debug, Clone, Copy)]
pub struct SystemClock {
    start: Instant,
}

impl SystemClock {
    pub fn new() -> Self {
        Self { start: Instant::now() }
    }
}

impl Default for SystemClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for SystemClock {
    fn now_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }
}

impl<C: Clock + ?Sized> Clock for Arc<C> {
    fn now_s(&self) -> f64 {
        (**self).now_s()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_clock_clones_share_time() {
        let a = SimClock::new(1.5);
        let b = a.clone();
        a.advance(0.25);
        assert_eq!(b.now_s(), 1.75);
        b.set(10.0);
        assert_eq!(a.now_s(), 10.0);
        assert_eq!(SimClock::default().now_s(), 0.0);
    }

    #[test]
    fn system_clock_is_monotonic_from_zero() {
        let c = SystemClock::new();
        let t0 = c.now_s();
        let t1 = c.now_s();
        assert!(t0 >= 0.0 && t1 >= t0 && t1 < 60.0);
    }
}
