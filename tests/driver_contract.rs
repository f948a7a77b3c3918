//! The `PtzDriver` contract: one suite of checks, written once, run against every driver (as linfa
//! runs one nearest-neighbour suite against every index). A driver joins with one line:
//! `driver_contract!(my_driver, MyHarness::new());` where the harness implements
//! [`DriverHarness`]. The simulated harness advances a `SimClock`; the ONVIF harness talks to a
//! virtual camera process on loopback (tests/onvif.rs) and sleeps in real time.

use hybridcam::clock::{Clock, SimClock};
use hybridcam::driver::sim::{PtzDynamics, SimPtzDriver};
use hybridcam::driver::{DriverError, PanRange, PtzDriver, PtzPose, PtzStatus};
use hybridcam::geom::{angle_diff_deg, wrap_deg};

/// What the contract needs to drive and observe one camera.
pub trait DriverHarness {
    fn driver(&mut self) -> &mut dyn PtzDriver;
    /// Lets `seconds` of (simulated or real) time pass.
    fn wait(&mut self, seconds: f64);
    /// Where the camera is right after construction, and where `home()` goes.
    fn home_pose(&self) -> PtzPose;
    /// How close "settled at the target" must be, degrees.
    fn tolerance_deg(&self) -> f64;
    /// Expected command-to-settle time of a move between two poses at rest, seconds.
    fn expected_settle_s(&self, from: PtzPose, to: PtzPose) -> f64;
    /// Status polling period, seconds.
    fn poll_s(&self) -> f64 {
        0.01
    }
}

/// Relative zoom tolerance for "settled at the target".
const ZOOM_REL_TOL: f64 = 0.02;

fn status(h: &mut dyn DriverHarness) -> PtzStatus {
    match h.driver().status() {
        Ok(s) => s,
        Err(e) => panic!("status failed: {e}"),
    }
}

fn ok(r: Result<(), DriverError>, what: &str) {
    if let Err(e) = r {
        panic!("{what} failed: {e}");
    }
}

/// Polls until the camera reports not moving; returns (elapsed seconds, final status).
fn wait_settled(h: &mut dyn DriverHarness, timeout_s: f64) -> (f64, PtzStatus) {
    let dt = h.poll_s();
    let mut elapsed = 0.0;
    loop {
        let s = status(h);
        if !s.moving {
            return (elapsed, s);
        }
        assert!(elapsed <= timeout_s, "still moving after {elapsed:.2} s (timeout {timeout_s:.2} s): {s:?}");
        h.wait(dt);
        elapsed += dt;
    }
}

fn assert_at(h: &dyn DriverHarness, got: PtzPose, want: PtzPose, what: &str) {
    assert!(
        got.approx_eq(&want, h.tolerance_deg(), ZOOM_REL_TOL),
        "{what}: at {got:?}, expected {want:?} (±{} °)",
        h.tolerance_deg()
    );
}

/// A target inside the limits, `dpan` away in pan from `from` and a little lower and more zoomed.
fn target_from(h: &mut dyn DriverHarness, from: PtzPose, dpan: f64) -> PtzPose {
    let l = h.driver().limits();
    let tilt = (from.tilt_deg - 15.0).clamp(l.tilt_min_deg, l.tilt_max_deg);
    let zoom = (from.zoom * 2.0).clamp(l.zoom_min, l.zoom_max);
    let pan = match l.pan {
        PanRange::Continuous => wrap_deg(from.pan_deg + dpan),
        PanRange::Limited { min_deg, max_deg } => (from.pan_deg + dpan).clamp(min_deg, max_deg),
    };
    PtzPose::new(pan, tilt, zoom)
}

/// Moves to `to` and waits until settled, checking it arrives.
fn go(h: &mut dyn DriverHarness, to: PtzPose) {
    let from = status(h).pose;
    ok(h.driver().move_absolute(to), "move_absolute");
    let budget = 2.0 * h.expected_settle_s(from, to) + 1.0;
    let (_, s) = wait_settled(h, budget);
    assert_at(h, s.pose, to, "after move");
}

pub fn check_starts_at_home_not_moving(h: &mut dyn DriverHarness) {
    let s = status(h);
    assert!(!s.moving, "moving right after construction: {s:?}");
    assert_at(h, s.pose, h.home_pose(), "after construction");
}

pub fn check_move_reports_moving_then_settles_on_time(h: &mut dyn DriverHarness) {
    let from = status(h).pose;
    let to = target_from(h, from, 90.0);
    let expected = h.expected_settle_s(from, to);
    let t0 = status(h).time_s;
    ok(h.driver().move_absolute(to), "move_absolute");
    h.wait(expected / 2.0);
    let mid = status(h);
    assert!(mid.moving, "not moving halfway through a {expected:.2} s move: {mid:?}");
    assert!(!mid.pose.approx_eq(&to, h.tolerance_deg(), ZOOM_REL_TOL), "arrived too early: {mid:?}");
    let (rest, s) = wait_settled(h, 2.0 * expected + 1.0);
    let took = expected / 2.0 + rest;
    let slack = (0.1 * expected).max(2.0 * h.poll_s());
    assert!(
        (took - expected).abs() <= slack,
        "settled after {took:.3} s, the speed limits imply {expected:.3} s (±{slack:.3})"
    );
    assert_at(h, s.pose, to, "after settling");
    assert!(s.time_s >= t0 + took - slack, "status time did not advance: {} → {}", t0, s.time_s);
    // Settled means it stays put.
    h.wait(0.5);
    let later = status(h);
    assert!(!later.moving);
    assert_at(h, later.pose, s.pose, "0.5 s after settling");
}

pub fn check_stop_halts_motion(h: &mut dyn DriverHarness) {
    let from = status(h).pose;
    let to = target_from(h, from, 150.0);
    let expected = h.expected_settle_s(from, to);
    ok(h.driver().move_absolute(to), "move_absolute");
    h.wait(0.5 * expected);
    ok(h.driver().stop(), "stop");
    let (_, s) = wait_settled(h, expected + 1.0);
    assert!(
        !s.pose.approx_eq(&to, h.tolerance_deg(), ZOOM_REL_TOL),
        "stop did not stop the move short of its target: {s:?}"
    );
    h.wait(1.0);
    let later = status(h);
    assert!(!later.moving, "moving again after stop: {later:?}");
    assert_at(h, later.pose, s.pose, "1 s after stop");
}

pub fn check_home_returns_home(h: &mut dyn DriverHarness) {
    let from = status(h).pose;
    let away = target_from(h, from, -70.0);
    go(h, away);
    ok(h.driver().home(), "home");
    let budget = 2.0 * h.expected_settle_s(away, h.home_pose()) + 1.0;
    let (_, s) = wait_settled(h, budget);
    assert_at(h, s.pose, h.home_pose(), "after home");
}

pub fn check_out_of_range_is_rejected_and_driver_still_works(h: &mut dyn DriverHarness) {
    let l = h.driver().limits();
    let home = h.home_pose();
    let bad = [
        ("tilt_deg", PtzPose { tilt_deg: l.tilt_max_deg + 10.0, ..home }),
        ("tilt_deg", PtzPose { tilt_deg: l.tilt_min_deg - 10.0, ..home }),
        ("zoom", PtzPose { zoom: l.zoom_max * 2.0, ..home }),
        ("zoom", PtzPose { zoom: l.zoom_min / 2.0, ..home }),
        ("pan_deg", PtzPose { pan_deg: f64::NAN, ..home }),
    ];
    for (field, pose) in bad {
        match h.driver().move_absolute(pose) {
            Err(DriverError::OutOfRange { field: f, .. }) => assert_eq!(f, field, "for {pose:?}"),
            other => panic!("{pose:?} should be rejected as out of range ({field}), got {other:?}"),
        }
    }
    let s = status(h);
    assert!(!s.moving, "a rejected command moved the camera: {s:?}");
    let to = target_from(h, home, 30.0);
    go(h, to);
}

pub fn check_pan_takes_short_way_across_seam(h: &mut dyn DriverHarness) {
    if let PanRange::Limited { min_deg, max_deg } = h.driver().limits().pan {
        if min_deg > -180.0 || max_deg < 180.0 {
            return; // no seam to cross on this camera
        }
    }
    let start = PtzPose { pan_deg: 170.0, ..status(h).pose };
    go(h, start);
    let to = PtzPose { pan_deg: -170.0, ..start };
    let expected = h.expected_settle_s(start, to);
    ok(h.driver().move_absolute(to), "move_absolute");
    let tol = h.tolerance_deg();
    let mut elapsed = 0.0;
    loop {
        let s = status(h);
        // The short way stays within 10° of ±180 (i.e. |pan| ≥ 170); the long way sweeps through 0.
        assert!(s.pose.pan_deg.abs() >= 170.0 - tol, "pan went the long way: {s:?}");
        if !s.moving {
            break;
        }
        assert!(elapsed <= 2.0 * expected + 1.0, "never settled: {s:?}");
        h.wait(h.poll_s());
        elapsed += h.poll_s();
    }
    assert!(angle_diff_deg(status(h).pose.pan_deg, -170.0).abs() <= tol);
    let slack = (0.1 * expected).max(2.0 * h.poll_s());
    assert!((elapsed - expected).abs() <= slack, "20° seam crossing took {elapsed:.3} s, expected {expected:.3}");
}

/// Generates one `#[test]` per contract check for a harness expression.
#[macro_export]
macro_rules! driver_contract {
    ($name:ident, $make:expr) => {
        driver_contract!($name, $make, );
    };
    // `$make` gives an Option: None (the peer is not available, already reported) skips the check.
    ($name:ident, optional $make:expr) => {
        mod $name {
            use super::*;
            #[test]
            fn starts_at_home_not_moving() { if let Some(mut h) = $make { check_starts_at_home_not_moving(&mut h) } }
            #[test]
            fn move_reports_moving_then_settles_on_time() {
                if let Some(mut h) = $make { check_move_reports_moving_then_settles_on_time(&mut h) }
            }
            #[test]
            fn stop_halts_motion() { if let Some(mut h) = $make { check_stop_halts_motion(&mut h) } }
            #[test]
            fn home_returns_home() { if let Some(mut h) = $make { check_home_returns_home(&mut h) } }
            #[test]
            fn out_of_range_is_rejected_and_driver_still_works() {
                if let Some(mut h) = $make { check_out_of_range_is_rejected_and_driver_still_works(&mut h) }
            }
            #[test]
            fn pan_takes_short_way_across_seam() { if let Some(mut h) = $make { check_pan_takes_short_way_across_seam(&mut h) } }
        }
    };
    ($name:ident, $make:expr, $(#[$attr:meta])*) => {
        mod $name {
            use super::*;
            $(#[$attr])* #[test]
            fn starts_at_home_not_moving() { check_starts_at_home_not_moving(&mut $make) }
            $(#[$attr])* #[test]
            fn move_reports_moving_then_settles_on_time() { check_move_reports_moving_then_settles_on_time(&mut $make) }
            $(#[$attr])* #[test]
            fn stop_halts_motion() { check_stop_halts_motion(&mut $make) }
            $(#[$attr])* #[test]
            fn home_returns_home() { check_home_returns_home(&mut $make) }
            $(#[$attr])* #[test]
            fn out_of_range_is_rejected_and_driver_still_works() {
                check_out_of_range_is_rejected_and_driver_still_works(&mut $make)
            }
            $(#[$attr])* #[test]
            fn pan_takes_short_way_across_seam() { check_pan_takes_short_way_across_seam(&mut $make) }
        }
    };
}

/// The simulated PTZ on a simulated clock: `wait` only moves the clock.
pub struct SimHarness {
    clock: SimClock,
    driver: SimPtzDriver,
    dynamics: PtzDynamics,
}

impl SimHarness {
    pub fn new() -> Self {
        Self::with_dynamics(PtzDynamics::default())
    }

    pub fn with_dynamics(dynamics: PtzDynamics) -> Self {
        let clock = SimClock::new(12.5); // not 0: times must be relative, not absolute
        match SimPtzDriver::builder(clock.clone()).dynamics(dynamics).build() {
            Ok(driver) => Self { clock, driver, dynamics },
            Err(e) => panic!("sim driver: {e}"),
        }
    }
}

impl DriverHarness for SimHarness {
    fn driver(&mut self) -> &mut dyn PtzDriver {
        &mut self.driver
    }
    fn wait(&mut self, seconds: f64) {
        self.clock.advance(seconds);
    }
    fn home_pose(&self) -> PtzPose {
        self.driver.home_pose()
    }
    fn tolerance_deg(&self) -> f64 {
        self.dynamics.settle_tolerance_deg
    }
    fn expected_settle_s(&self, from: PtzPose, to: PtzPose) -> f64 {
        self.dynamics.predicted_settle_time(from, to)
    }
}

driver_contract!(sim_default, SimHarness::new());
// A fast, low-latency camera: different regime (triangular profiles, zoom-dominated moves).
driver_contract!(
    sim_fast,
    SimHarness::with_dynamics(PtzDynamics {
        latency_s: 0.02,
        max_speed_deg_s: 400.0,
        max_accel_deg_s2: 2000.0,
        zoom_rate_per_s: 10.0,
        settle_tolerance_deg: 0.05,
    })
);

/// The ONVIF driver against the ipycam-based virtual camera, in real time. `wait` sleeps so that
/// the waits add up to real elapsed time: it subtracts the time spent in driver calls since the
/// previous wait (the contract counts only the waits).
pub struct OnvifHarness {
    driver: hybridcam::driver::onvif::OnvifDriver,
    calibration: hybridcam::driver::onvif::OnvifCalibration,
    last_wait_end: std::time::Instant,
    _peer: crate::onvif::IpycamPeer,
}

impl OnvifHarness {
    pub fn new() -> Option<Self> {
        let peer = crate::onvif::IpycamPeer::start()?;
        let driver = peer.connect(crate::onvif::test_options()).unwrap_or_else(|e| panic!("ONVIF connect: {e}"));
        let calibration = crate::onvif::peer_calibration();
        Some(Self { driver, calibration, last_wait_end: std::time::Instant::now(), _peer: peer })
    }
}

impl DriverHarness for OnvifHarness {
    fn driver(&mut self) -> &mut dyn PtzDriver {
        &mut self.driver
    }
    fn wait(&mut self, seconds: f64) {
        let spent = self.last_wait_end.elapsed().as_secs_f64();
        std::thread::sleep(std::time::Duration::from_secs_f64((seconds - spent).max(0.0)));
        self.last_wait_end = std::time::Instant::now();
    }
    fn home_pose(&self) -> PtzPose {
        self.calibration.to_pose(hybridcam::driver::onvif_msg::Generic { pan: 0.0, tilt: 0.0, zoom: 0.0 })
    }
    fn tolerance_deg(&self) -> f64 {
        0.5
    }
    fn expected_settle_s(&self, from: PtzPose, to: PtzPose) -> f64 {
        // The peer moves every axis at PEER_SPEED generic units per second, no acceleration.
        let (a, b) = (self.calibration.to_generic(&from), self.calibration.to_generic(&to));
        let d = (a.pan - b.pan).abs().max((a.tilt - b.tilt).abs()).max((a.zoom - b.zoom).abs());
        d / crate::onvif::PEER_SPEED
    }
    fn poll_s(&self) -> f64 {
        0.05
    }
}

driver_contract!(onvif_ipycam, optional OnvifHarness::new());

/// The suite must catch a broken driver: a driver that ignores speed limits (teleports) fails the
/// timing check.
#[test]
#[should_panic(expected = "not moving halfway")]
fn contract_catches_a_teleporting_driver() {
    struct Teleport(SimHarness, PtzPose);
    impl PtzDriver for Teleport {
        fn name(&self) -> &str {
            "teleport"
        }
        fn limits(&self) -> hybridcam::driver::PtzLimits {
            self.0.driver.limits()
        }
        fn move_absolute(&mut self, t: PtzPose) -> Result<(), DriverError> {
            self.1 = t;
            Ok(())
        }
        fn stop(&mut self) -> Result<(), DriverError> {
            Ok(())
        }
        fn status(&mut self) -> Result<PtzStatus, DriverError> {
            Ok(PtzStatus { pose: self.1, moving: false, time_s: self.0.clock.now_s() })
        }
        fn home(&mut self) -> Result<(), DriverError> {
            self.1 = self.0.driver.home_pose();
            Ok(())
        }
    }
    struct TeleportHarness(Teleport);
    impl DriverHarness for TeleportHarness {
        fn driver(&mut self) -> &mut dyn PtzDriver {
            &mut self.0
        }
        fn wait(&mut self, s: f64) {
            self.0 .0.clock.advance(s);
        }
        fn home_pose(&self) -> PtzPose {
            self.0 .0.driver.home_pose()
        }
        fn tolerance_deg(&self) -> f64 {
            0.1
        }
        fn expected_settle_s(&self, from: PtzPose, to: PtzPose) -> f64 {
            PtzDynamics::default().predicted_settle_time(from, to)
        }
    }
    let sim = SimHarness::new();
    let home = sim.driver.home_pose();
    check_move_reports_moving_then_settles_on_time(&mut TeleportHarness(Teleport(sim, home)));
}
