//! A driver that (re)connects by itself: a real camera may be off when the service starts, or
//! drop off the network later, and the service must keep running and pick it up again.
//!
//! [`Reconnecting`] wraps a connect function. Until it succeeds every call fails with
//! [`DriverError::NotConnected`] (or the connect error itself when an attempt was made), and
//! attempts are spaced by exponential backoff on the given [`Clock`]. A call that fails with a
//! transport error drops the session, so the next call after the backoff reconnects; timeouts,
//! refusals and protocol errors keep it (the camera is there, it just said no or was slow).

use super::{DriverError, PtzDriver, PtzLimits, PtzOp, PtzPose, PtzStatus};
use crate::clock::Clock;
use crate::source::Backoff;
use std::sync::Arc;

/// The connect function: builds a fresh session.
pub type Connect = Box<dyn FnMut() -> Result<Box<dyn PtzDriver>, DriverError> + Send>;

/// See the module docs.
pub struct Reconnecting {
    name: String,
    connect: Connect,
    session: Option<Box<dyn PtzDriver>>,
    /// Known before connecting (the site's calibration), so the loop can plan while offline.
    limits: PtzLimits,
    clock: Arc<dyn Clock>,
    /// Spacing of connection attempts (the camera links' schedule).
    backoff: Backoff,
    /// No attempt before this time.
    next_attempt_s: f64,
    /// Failed attempts since the last session.
    failures: u32,
    connects: u64,
}

impl Reconnecting {
    /// Does not connect yet: the first call does.
    pub fn new(name: impl Into<String>, limits: PtzLimits, clock: Arc<dyn Clock>, backoff: Backoff, connect: Connect) -> Self {
        Self {
            name: name.into(),
            connect,
            session: None,
            limits,
            clock,
            next_attempt_s: f64::NEG_INFINITY,
            failures: 0,
            backoff,
            connects: 0,
        }
    }

    /// True while a session is open.
    pub fn connected(&self) -> bool {
        self.session.is_some()
    }

    /// Sessions opened so far (1 after the first connect; more after reconnects).
    pub fn connects(&self) -> u64 {
        self.connects
    }

    /// The open session, connecting first if the backoff allows.
    fn session(&mut self, op: PtzOp) -> Result<&mut Box<dyn PtzDriver>, DriverError> {
        if self.session.is_none() {
            let now = self.clock.now_s();
            if now < self.next_attempt_s {
                return Err(DriverError::NotConnected { op });
            }
            match (self.connect)() {
                Ok(d) => {
                    self.connects += 1;
                    self.failures = 0;
                    if self.connects > 1 {
                        tracing::info!("PTZ {}: reconnected", self.name);
                    }
                    self.session = Some(d);
                }
                Err(e) => {
                    self.failures += 1;
                    self.next_attempt_s = now + self.backoff.delay_s(self.failures);
                    return Err(e);
                }
            }
        }
        self.session.as_mut().ok_or(DriverError::NotConnected { op })
    }

    fn call<T>(&mut self, op: PtzOp, f: impl FnOnce(&mut dyn PtzDriver) -> Result<T, DriverError>) -> Result<T, DriverError> {
        let session = self.session(op)?;
        let r = f(session.as_mut());
        if let Err(DriverError::Transport { .. }) = &r {
            let wait_s = self.backoff.delay_s(1);
            tracing::warn!("PTZ {}: connection lost; reconnecting in {wait_s:.1} s", self.name);
            self.session = None;
            self.failures = 1;
            self.next_attempt_s = self.clock.now_s() + wait_s;
        }
        r
    }
}

impl PtzDriver for Reconnecting {
    fn name(&self) -> &str {
        &self.name
    }

    fn limits(&self) -> PtzLimits {
        self.session.as_ref().map_or(self.limits, |s| s.limits())
    }

    fn move_absolute(&mut self, target: PtzPose) -> Result<(), DriverError> {
        self.call(PtzOp::MoveAbsolute, |d| d.move_absolute(target))
    }

    fn stop(&mut self) -> Result<(), DriverError> {
        self.call(PtzOp::Stop, |d| d.stop())
    }

    fn status(&mut self) -> Result<PtzStatus, DriverError> {
        self.call(PtzOp::Status, |d| d.status())
    }

    fn home(&mut self) -> Result<(), DriverError> {
        self.call(PtzOp::Home, |d| d.home())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::SimClock;
    use crate::driver::sim::SimPtzDriver;
    use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};

    /// A camera that is "on the network" while `up` is set.
    fn flaky(clock: &SimClock, up: Arc<AtomicBool>, attempts: Arc<AtomicU32>) -> Reconnecting {
        let c = clock.clone();
        let limits = SimPtzDriver::builder(clock.clone()).build().unwrap().limits();
        let connect: Connect = Box::new(move || {
            attempts.fetch_add(1, Ordering::SeqCst);
            if up.load(Ordering::SeqCst) {
                Ok(Box::new(SimPtzDriver::builder(c.clone()).build().unwrap()) as Box<dyn PtzDriver>)
            } else {
                Err(DriverError::Transport { op: PtzOp::Connect, detail: "connection refused".into() })
            }
        });
        Reconnecting::new("test", limits, Arc::new(clock.clone()), Backoff { initial_s: 1.0, max_s: 4.0, factor: 2.0 }, connect)
    }

    #[test]
    fn connects_late_with_backoff_and_works_once_the_camera_is_up() {
        let clock = SimClock::new(0.0);
        let (up, attempts) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicU32::new(0)));
        let mut d = flaky(&clock, Arc::clone(&up), Arc::clone(&attempts));
        assert!(matches!(d.status(), Err(DriverError::Transport { .. })));
        // Within the backoff: no new attempt, a clear "not connected".
        clock.advance(0.5);
        assert_eq!(d.status().unwrap_err(), DriverError::NotConnected { op: PtzOp::Status });
        assert_eq!(attempts.load(Ordering::SeqCst), 1);
        // Attempts at 1 s, then 1 + 2 = 3 s, then 3 + 4 = 7 s (capped at 4 s).
        let mut tried_at = Vec::new();
        for step in 1..=80 {
            clock.set(0.5 + f64::from(step) * 0.1);
            let before = attempts.load(Ordering::SeqCst);
            let _ = d.status();
            if attempts.load(Ordering::SeqCst) > before {
                tried_at.push((clock.now_s() * 10.0).round() / 10.0);
            }
        }
        assert_eq!(tried_at, vec![1.0, 3.0, 7.0]);
        up.store(true, Ordering::SeqCst);
        clock.set(11.0);
        assert!(d.status().is_ok());
        assert!(d.connected() && d.connects() == 1);
    }

    #[test]
    fn a_lost_connection_is_reopened() {
        let clock = SimClock::new(0.0);
        let (up, attempts) = (Arc::new(AtomicBool::new(true)), Arc::new(AtomicU32::new(0)));
        let mut d = flaky(&clock, Arc::clone(&up), Arc::clone(&attempts));
        d.move_absolute(PtzPose::new(10.0, -20.0, 2.0)).unwrap();
        assert!(matches!(d.move_absolute(PtzPose::new(0.0, 0.0, 1e6)), Err(DriverError::OutOfRange { .. })));
        assert!(d.connected(), "a refused command keeps the session");
        // A transport failure inside a session drops it; the next call after the backoff reconnects.
        let err = d.call(PtzOp::Status, |_| Err::<(), _>(DriverError::Transport { op: PtzOp::Status, detail: "reset".into() }));
        assert!(err.is_err() && !d.connected());
        assert_eq!(d.status().unwrap_err(), DriverError::NotConnected { op: PtzOp::Status });
        clock.advance(1.0);
        assert!(d.status().is_ok());
        assert_eq!(d.connects(), 2);
    }
}
