//! The reconnect logic of a network camera, as pure functions of a caller-supplied time so it can
//! be tested with a simulated clock: the exponential backoff schedule and the link's state machine
//! (connected, frames flowing, stalled, failed, waiting to retry).

use super::CameraState;
use serde::{Deserialize, Serialize};

/// Exponential backoff between reconnect attempts: attempt 1 waits `initial_s`, each further
/// attempt `factor` times longer, never more than `max_s`. Retries never stop (a site camera that
/// comes back after an hour must be picked up again); the bound is on the delay.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Backoff {
    pub initial_s: f64,
    pub max_s: f64,
    pub factor: f64,
}

impl Default for Backoff {
    fn default() -> Self {
        Self { initial_s: 0.5, max_s: 30.0, factor: 2.0 }
    }
}

impl Backoff {
    /// Why the schedule is unusable (`None`: it is fine); the config names the key.
    pub fn problem(&self) -> Option<String> {
        if !(self.initial_s.is_finite() && self.initial_s > 0.0) {
            return Some(format!("initial_s = {} must be > 0", self.initial_s));
        }
        if !(self.max_s.is_finite() && self.max_s >= self.initial_s) {
            return Some(format!("max_s = {} must be ≥ initial_s ({})", self.max_s, self.initial_s));
        }
        if !(self.factor.is_finite() && self.factor >= 1.0) {
            return Some(format!("factor = {} must be ≥ 1", self.factor));
        }
        None
    }

    /// Seconds to wait before attempt `attempt` (1-based; 0 is treated as 1).
    pub fn delay_s(&self, attempt: u32) -> f64 {
        let n = attempt.max(1) - 1;
        // powi saturates to +inf for huge n; min() brings it back to the cap.
        (self.initial_s * self.factor.powi(n.min(1000) as i32)).min(self.max_s)
    }
}

/// One camera link over time. The caller reports what happened (`connected`, `frame`, `failed`)
/// with the time it happened; the link says whether to (re)connect now and whether frames have
/// stopped coming.
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    backoff: Backoff,
    stall_timeout_s: f64,
    state: CameraState,
    /// Failed attempts since frames last flowed.
    attempt: u32,
    next_try_s: f64,
    /// When the last frame (or, before the first one, the connection) came.
    last_alive_s: f64,
    connected: bool,
    /// Frames received since the last connect (a connect only counts as a reconnect once it has
    /// delivered; an open that yields nothing keeps the backoff growing).
    flowing: bool,
    ever_flowed: bool,
    reconnects: u64,
}

impl Link {
    /// A link not yet connected; the first attempt is due at once.
    pub fn new(backoff: Backoff, stall_timeout_s: f64) -> Self {
        Self {
            backoff,
            stall_timeout_s,
            state: CameraState::Connecting { attempt: 1 },
            attempt: 0,
            next_try_s: f64::NEG_INFINITY,
            last_alive_s: 0.0,
            connected: false,
            flowing: false,
            ever_flowed: false,
            reconnects: 0,
        }
    }

    pub fn state(&self) -> &CameraState {
        &self.state
    }

    /// Successful reconnects (connections that delivered frames after an earlier one had).
    pub fn reconnects(&self) -> u64 {
        self.reconnects
    }

    /// True when disconnected and the backoff delay has passed.
    pub fn should_connect(&self, now_s: f64) -> bool {
        !self.connected && now_s >= self.next_try_s
    }

    /// Seconds until the next attempt is due (0 when due or connected).
    pub fn wait_s(&self, now_s: f64) -> f64 {
        if self.connected {
            0.0
        } else {
            (self.next_try_s - now_s).max(0.0)
        }
    }

    /// Called just before an attempt to connect.
    pub fn connecting(&mut self) {
        self.state = CameraState::Connecting { attempt: self.attempt + 1 };
    }

    /// The source opened. It is not "up" before its first frame.
    pub fn connected(&mut self, now_s: f64) {
        self.connected = true;
        self.flowing = false;
        self.last_alive_s = now_s;
    }

    /// A frame arrived.
    pub fn frame(&mut self, now_s: f64) {
        if !self.flowing {
            if self.ever_flowed {
                self.reconnects += 1;
            }
            self.flowing = true;
            self.ever_flowed = true;
        }
        self.attempt = 0;
        self.last_alive_s = now_s;
        self.state = CameraState::Up;
    }

    /// The open or a read failed, or the stream stalled: disconnect and schedule the next attempt.
    pub fn failed(&mut self, now_s: f64, reason: impl Into<String>) {
        self.connected = false;
        self.flowing = false;
        self.attempt = self.attempt.saturating_add(1);
        let wait = self.backoff.delay_s(self.attempt);
        self.next_try_s = now_s + wait;
        self.state = CameraState::Reconnecting { attempt: self.attempt, reason: reason.into(), retry_in_s: wait };
    }

    /// Connected, yet nothing arrived for longer than the stall timeout.
    pub fn stalled(&self, now_s: f64) -> bool {
        self.connected && now_s - self.last_alive_s > self.stall_timeout_s
    }

    /// The state as a reader who cannot wait for the blocked reader thread should see it at
    /// `now_s`: a link that is up but has been silent beyond the stall timeout is down.
    pub fn state_at(&self, now_s: f64) -> CameraState {
        if self.stalled(now_s) {
            CameraState::Down { reason: format!("no frame for {:.1} s", now_s - self.last_alive_s) }
        } else {
            self.state.clone()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::{Clock, SimClock};

    #[test]
    fn backoff_doubles_up_to_the_cap() {
        let b = Backoff { initial_s: 0.5, max_s: 4.0, factor: 2.0 };
        let d: Vec<f64> = (1..=7).map(|a| b.delay_s(a)).collect();
        assert_eq!(d, vec![0.5, 1.0, 2.0, 4.0, 4.0, 4.0, 4.0]);
        assert_eq!(b.delay_s(0), 0.5);
        assert_eq!(b.delay_s(u32::MAX), 4.0);
        assert!(b.problem().is_none());
        assert!(Backoff { factor: 0.5, ..b }.problem().unwrap().contains("factor"));
        assert!(Backoff { max_s: 0.1, ..b }.problem().unwrap().contains("max_s"));
        assert!(Backoff { initial_s: 0.0, ..b }.problem().unwrap().contains("initial_s"));
    }

    /// A camera that fails to open three times, comes up, stalls, and comes back: the attempts
    /// follow the schedule on the simulated clock and the backoff restarts once frames flow.
    #[test]
    fn link_schedule_on_a_simulated_clock() {
        let clock = SimClock::new(0.0);
        let b = Backoff { initial_s: 1.0, max_s: 3.0, factor: 2.0 };
        let mut l = Link::new(b, 5.0);
        let mut attempts = Vec::new();
        // Poll every 0.25 s; the first three opens fail.
        while attempts.len() < 4 {
            let now = clock.now_s();
            if l.should_connect(now) {
                l.connecting();
                attempts.push(now);
                if attempts.len() < 4 {
                    l.failed(now, "connection refused");
                } else {
                    l.connected(now);
                }
            }
            clock.advance(0.25);
        }
        assert_eq!(attempts, vec![0.0, 1.0, 3.0, 6.0]);
        assert_eq!(l.state(), &CameraState::Connecting { attempt: 4 });
        l.frame(6.1);
        assert_eq!(l.state(), &CameraState::Up);
        assert_eq!(l.reconnects(), 0, "the first connection is not a reconnect");
        assert!(!l.stalled(11.0));
        assert!(l.stalled(11.2));
        assert!(matches!(l.state_at(11.2), CameraState::Down { .. }));
        l.failed(11.2, "no frame for 5.1 s");
        assert!(matches!(l.state(), CameraState::Reconnecting { attempt: 1, retry_in_s, .. } if *retry_in_s == 1.0));
        assert!(!l.should_connect(12.1) && l.should_connect(12.2));
        assert!((l.wait_s(11.7) - 0.5).abs() < 1e-9);
        l.connected(12.2);
        assert_eq!(l.reconnects(), 0, "not a reconnect before frames flow");
        l.frame(12.3);
        assert_eq!(l.reconnects(), 1);
        assert_eq!(l.state(), &CameraState::Up);
    }
}
