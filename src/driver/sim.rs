//! The simulated PTZ: a pure, deterministic motion model ([`PtzMechanics`]) and a driver over it
//! ([`SimPtzDriver`]) that implements the same [`PtzDriver`] trait as a real camera.
//!
//! Motion model (per axis, exact, no integration error): a command takes effect `latency_s` after
//! it is sent; pan and tilt then follow a time-optimal trapezoidal profile (accelerate at
//! `max_accel_deg_s2`, cruise at `max_speed_deg_s`, decelerate) that ends *exactly* on the target;
//! zoom changes at a constant rate in log space (×`zoom_rate_per_s` per second), which is how real
//! zoom lenses feel (1x→2x takes as long as 12x→24x). Pan is continuous and moves the short way.
//! Re-targeting while moving starts from the current velocity, so a reversal first brakes
//! (possibly passing the new target — that is physics, not overshoot of a settled move).

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, MutexGuard};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::{DriverError, PanRange, PtzDriver, PtzLimits, PtzOp, PtzPose, PtzStatus};
use crate::clock::Clock;
use crate::geom::{angle_diff_deg, wrap_deg};

/// The simulated camera's dynamics (scenario-file section; all fields required).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PtzDynamics {
    /// Seconds from sending a command until the camera starts acting on it.
    pub latency_s: f64,
    /// Pan/tilt speed limit, degrees per second.
    pub max_speed_deg_s: f64,
    /// Pan/tilt acceleration limit (also used for braking), degrees per second².
    pub max_accel_deg_s2: f64,
    /// Zoom factor multiplies by this per second while zooming in (divides zooming out); > 1.
    pub zoom_rate_per_s: f64,
    /// How close a settled pose counts as "at the target", degrees (for callers and tests; the
    /// model itself stops exactly on the target).
    pub settle_tolerance_deg: f64,
}

impl Default for PtzDynamics {
    /// A slow dome PTZ: 0.15 s latency, 120 °/s, 400 °/s², 1x→24x in ≈2.5 s (24^(1/2.5) ≈ 3.57).
    fn default() -> Self {
        Self {
            latency_s: 0.15,
            max_speed_deg_s: 120.0,
            max_accel_deg_s2: 400.0,
            zoom_rate_per_s: 3.57,
            settle_tolerance_deg: 0.1,
        }
    }
}

/// Invalid [`PtzDynamics`].
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DynamicsError {
    #[error("PTZ dynamics: {field} = {value} is invalid: {problem}")]
    Invalid { field: &'static str, value: f64, problem: &'static str },
}

impl PtzDynamics {
    /// Checks every field is finite and in its meaningful range.
    pub fn validate(&self) -> Result<(), DynamicsError> {
        let checks: [(&'static str, f64, bool, &'static str); 5] = [
            ("latency_s", self.latency_s, self.latency_s >= 0.0, "must be ≥ 0"),
            ("max_speed_deg_s", self.max_speed_deg_s, self.max_speed_deg_s > 0.0, "must be > 0"),
            ("max_accel_deg_s2", self.max_accel_deg_s2, self.max_accel_deg_s2 > 0.0, "must be > 0"),
            ("zoom_rate_per_s", self.zoom_rate_per_s, self.zoom_rate_per_s > 1.0, "must be > 1"),
            ("settle_tolerance_deg", self.settle_tolerance_deg, self.settle_tolerance_deg > 0.0, "must be > 0"),
        ];
        for (field, value, ok, problem) in checks {
            if !value.is_finite() || !ok {
                return Err(DynamicsError::Invalid { field, value, problem });
            }
        }
        Ok(())
    }

    /// Time of a rest-to-rest pan/tilt move over `dist_deg` (trapezoid, or triangle when the
    /// speed limit is never reached).
    pub fn axis_move_time(&self, dist_deg: f64) -> f64 {
        let (v, a) = (self.max_speed_deg_s, self.max_accel_deg_s2);
        let d = dist_deg.abs();
        if d >= v * v / a {
            d / v + v / a
        } else {
            2.0 * (d / a).sqrt()
        }
    }

    /// Time of a zoom change from `from` to `to` (both > 0).
    pub fn zoom_move_time(&self, from: f64, to: f64) -> f64 {
        (to / from).ln().abs() / self.zoom_rate_per_s.ln()
    }

    /// Command-to-settle time of a move between two poses at rest: latency plus the slowest axis.
    /// The delay-aware lead uses it as its first guess before real settle times are measured.
    pub fn predicted_settle_time(&self, from: PtzPose, to: PtzPose) -> f64 {
        let pan = self.axis_move_time(angle_diff_deg(to.pan_deg, from.pan_deg));
        let tilt = self.axis_move_time(to.tilt_deg - from.tilt_deg);
        let zoom = self.zoom_move_time(from.zoom, to.zoom);
        self.latency_s + pan.max(tilt).max(zoom)
    }
}

/// One constant-acceleration piece of an axis profile.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Segment {
    dur: f64,
    acc: f64,
}

/// One pan or tilt axis: state plus the remaining planned profile (at most 4 segments:
/// brake + accelerate + cruise + decelerate).
#[derive(Debug, Clone, PartialEq)]
struct Axis {
    pos: f64,
    vel: f64,
    /// Where the plan ends; the position is snapped to it when the plan completes.
    end: f64,
    segs: [Segment; 4],
    n: usize,
    i: usize,
}

impl Axis {
    fn at(pos: f64) -> Self {
        Self { pos, vel: 0.0, end: pos, segs: [Segment::default(); 4], n: 0, i: 0 }
    }

    fn busy(&self) -> bool {
        self.i < self.n
    }

    fn push(&mut self, dur: f64, acc: f64) {
        if dur > 0.0 {
            self.segs[self.n] = Segment { dur, acc };
            self.n += 1;
        }
    }

    /// Plans the time-optimal move from the current (pos, vel) to rest at `target`.
    fn plan_to(&mut self, target: f64, vmax: f64, a: f64) {
        self.n = 0;
        self.i = 0;
        self.end = target;
        let d = target - self.pos;
        // Work in the frame where the target is ahead (s = +1) — or, for d = 0, where we brake.
        let s = if d > 0.0 || (d == 0.0 && self.vel < 0.0) { 1.0 } else { -1.0 };
        let mut dist = s * d;
        let mut u = s * self.vel;
        if dist == 0.0 && u == 0.0 {
            return;
        }
        if u < 0.0 {
            // Moving away: brake to rest first; the target is then further away.
            self.push(-u / a, s * a);
            dist += u * u / (2.0 * a);
            u = 0.0;
        }
        let brake = u * u / (2.0 * a);
        if brake > dist {
            // Cannot stop in time: brake (passing the target), then come back from rest.
            self.push(u / a, -s * a);
            let back = brake - dist;
            self.push_rest_to_rest(back, -s, vmax, a);
            return;
        }
        let peak = (a * dist + u * u / 2.0).sqrt();
        if peak <= vmax {
            self.push((peak - u) / a, s * a);
            self.push(peak / a, -s * a);
        } else {
            let accel_d = (vmax * vmax - u * u) / (2.0 * a);
            let decel_d = vmax * vmax / (2.0 * a);
            self.push((vmax - u) / a, s * a);
            self.push((dist - accel_d - decel_d) / vmax, 0.0);
            self.push(vmax / a, -s * a);
        }
    }

    fn push_rest_to_rest(&mut self, dist: f64, s: f64, vmax: f64, a: f64) {
        let peak = (a * dist).sqrt();
        if peak <= vmax {
            self.push(peak / a, s * a);
            self.push(peak / a, -s * a);
        } else {
            self.push(vmax / a, s * a);
            self.push(dist / vmax - vmax / a, 0.0);
            self.push(vmax / a, -s * a);
        }
    }

    /// Plans braking to rest at full deceleration (the stop command).
    fn plan_stop(&mut self, a: f64) {
        self.n = 0;
        self.i = 0;
        self.end = self.pos + self.vel * self.vel.abs() / (2.0 * a);
        self.push(self.vel.abs() / a, -self.vel.signum() * a);
    }

    /// Moves the state `dt` seconds along the plan (closed form per segment).
    fn advance(&mut self, mut dt: f64) {
        while dt > 0.0 && self.busy() {
            let seg = &mut self.segs[self.i];
            let h = dt.min(seg.dur);
            seg.dur -= h;
            dt -= h;
            if self.i + 1 == self.n {
                // Every plan ends with braking to rest at `end`: evaluate that piece backwards from
                // the end point so rounding can never carry the camera past its target.
                let r = seg.dur;
                self.pos = self.end + 0.5 * seg.acc * r * r;
                self.vel = -seg.acc * r;
            } else {
                self.pos += self.vel * h + 0.5 * seg.acc * h * h;
                self.vel += seg.acc * h;
            }
            if seg.dur <= 0.0 {
                self.i += 1;
            }
        }
        if !self.busy() {
            // Exactly on the planned end point, at rest: no accumulated rounding, no creep.
            self.pos = self.end;
            self.vel = 0.0;
        }
    }
}

/// The zoom axis: constant speed in log(zoom).
#[derive(Debug, Clone, Copy, PartialEq)]
struct ZoomAxis {
    zoom: f64,
    target: f64,
}

impl ZoomAxis {
    fn advance(&mut self, dt: f64, log_rate: f64) {
        if self.zoom == self.target || dt <= 0.0 {
            return;
        }
        let remaining = (self.target / self.zoom).ln();
        let step = log_rate * dt;
        if step >= remaining.abs() {
            self.zoom = self.target;
        } else {
            self.zoom *= (step * remaining.signum()).exp();
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Command {
    Move(PtzPose),
    Stop,
}

/// Current rates of the simulated camera (for motion blur in rendered frames).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PtzVelocity {
    pub pan_deg_s: f64,
    pub tilt_deg_s: f64,
    /// d ln(zoom) / dt.
    pub zoom_log_per_s: f64,
}

/// The pure motion model of the simulated PTZ. Deterministic: the same commands and `advance_to`
/// times give the same poses bit for bit; other step patterns agree to rounding (each piece is
/// evaluated in closed form, not integrated) and every move ends exactly on its target.
#[derive(Debug, Clone)]
pub struct PtzMechanics {
    dyn_: PtzDynamics,
    t: f64,
    /// Unwrapped pan (re-wrapped whenever a new command is planned).
    pan: Axis,
    tilt: Axis,
    zoom: ZoomAxis,
    /// Commands sent but not yet in effect: (time they take effect, command), in sending order.
    pending: VecDeque<(f64, Command)>,
}

impl PtzMechanics {
    /// A camera at rest at `pose` at time `t_s`.
    pub fn new(dynamics: PtzDynamics, pose: PtzPose, t_s: f64) -> Result<Self, DynamicsError> {
        dynamics.validate()?;
        Ok(Self {
            dyn_: dynamics,
            t: t_s,
            pan: Axis::at(wrap_deg(pose.pan_deg)),
            tilt: Axis::at(pose.tilt_deg),
            zoom: ZoomAxis { zoom: pose.zoom, target: pose.zoom },
            pending: VecDeque::new(),
        })
    }

    pub fn dynamics(&self) -> &PtzDynamics {
        &self.dyn_
    }

    /// The time the model has been advanced to.
    pub fn time_s(&self) -> f64 {
        self.t
    }

    /// Sends a move to `target` at time `t_s`; it takes effect at `t_s + latency_s` (never before
    /// the model's current time). The caller validates limits.
    pub fn command(&mut self, target: PtzPose, t_s: f64) {
        self.enqueue(Command::Move(target), t_s);
    }

    /// Sends a stop at time `t_s` (same latency as a move): pan/tilt brake at full deceleration,
    /// zoom stops at once.
    pub fn stop(&mut self, t_s: f64) {
        self.enqueue(Command::Stop, t_s);
    }

    fn enqueue(&mut self, cmd: Command, t_s: f64) {
        let at = (t_s + self.dyn_.latency_s).max(self.t);
        let at = self.pending.back().map_or(at, |(last, _)| at.max(*last));
        self.pending.push_back((at, cmd));
    }

    /// Advances the model to `t_s` (earlier times are ignored: the model never runs backwards).
    pub fn advance_to(&mut self, t_s: f64) {
        while let Some(&(at, cmd)) = self.pending.front() {
            if at > t_s {
                break;
            }
            self.advance_axes(at);
            self.apply(cmd);
            self.pending.pop_front();
        }
        self.advance_axes(t_s);
    }

    fn advance_axes(&mut self, t_s: f64) {
        let dt = t_s - self.t;
        if dt <= 0.0 {
            return;
        }
        self.pan.advance(dt);
        self.tilt.advance(dt);
        self.zoom.advance(dt, self.dyn_.zoom_rate_per_s.ln());
        self.t = t_s;
    }

    fn apply(&mut self, cmd: Command) {
        let (v, a) = (self.dyn_.max_speed_deg_s, self.dyn_.max_accel_deg_s2);
        // Re-wrap the unwrapped pan (and its plan end) so it never drifts to huge values.
        let shift = self.pan.pos - wrap_deg(self.pan.pos);
        self.pan.pos -= shift;
        self.pan.end -= shift;
        match cmd {
            Command::Move(p) => {
                let pan_target = self.pan.pos + angle_diff_deg(p.pan_deg, wrap_deg(self.pan.pos));
                self.pan.plan_to(pan_target, v, a);
                self.tilt.plan_to(p.tilt_deg, v, a);
                self.zoom.target = p.zoom;
            }
            Command::Stop => {
                self.pan.plan_stop(a);
                self.tilt.plan_stop(a);
                self.zoom.target = self.zoom.zoom;
            }
        }
    }

    /// Current pose, pan wrapped to (−180, 180].
    pub fn pose(&self) -> PtzPose {
        PtzPose { pan_deg: wrap_deg(self.pan.pos), tilt_deg: self.tilt.pos, zoom: self.zoom.zoom }
    }

    /// True while a command is pending or any axis is still moving.
    pub fn moving(&self) -> bool {
        !self.pending.is_empty() || self.pan.busy() || self.tilt.busy() || self.zoom.zoom != self.zoom.target
    }

    /// Current rates (zero at rest).
    pub fn velocity(&self) -> PtzVelocity {
        let z = &self.zoom;
        let zoom_log_per_s = if z.zoom == z.target {
            0.0
        } else {
            self.dyn_.zoom_rate_per_s.ln() * (z.target - z.zoom).signum()
        };
        PtzVelocity { pan_deg_s: self.pan.vel, tilt_deg_s: self.tilt.vel, zoom_log_per_s }
    }
}

/// A fault the simulated driver returns instead of executing a command (for service tests).
#[derive(Debug, Clone, PartialEq)]
pub enum InjectedFault {
    /// Fail with [`DriverError::Timeout`] after the given (reported, not waited) time.
    Timeout { after_s: f64 },
    /// Fail with [`DriverError::Rejected`] with this reason.
    Rejected { reason: String },
}

/// Builder for [`SimPtzDriver`].
pub struct SimPtzDriverBuilder {
    clock: Box<dyn Clock>,
    name: String,
    dynamics: PtzDynamics,
    limits: PtzLimits,
    home: PtzPose,
    faults: Option<(u32, InjectedFault)>,
}

impl SimPtzDriverBuilder {
    pub fn name(mut self, name: impl Into<String>) -> Self {
        self.name = name.into();
        self
    }
    pub fn dynamics(mut self, d: PtzDynamics) -> Self {
        self.dynamics = d;
        self
    }
    pub fn limits(mut self, l: PtzLimits) -> Self {
        self.limits = l;
        self
    }
    /// Home pose; the camera starts there, at rest.
    pub fn home(mut self, p: PtzPose) -> Self {
        self.home = p;
        self
    }
    /// Test hook: the next `n` commands (move_absolute, stop, home — not status) fail with `fault`
    /// and have no effect. Commands rejected as out of range do not use up a fault.
    pub fn fail_next_commands(mut self, n: u32, fault: InjectedFault) -> Self {
        self.faults = Some((n, fault));
        self
    }
    pub fn build(self) -> Result<SimPtzDriver, DynamicsError> {
        let t = self.clock.now_s();
        let mech = PtzMechanics::new(self.dynamics, self.home, t)?;
        Ok(SimPtzDriver {
            name: self.name,
            mech: Arc::new(Mutex::new(mech)),
            clock: self.clock,
            limits: self.limits,
            home: self.home,
            faults: self.faults,
        })
    }
}

/// The simulated PTZ camera behind the [`PtzDriver`] trait.
///
/// The mechanics sit behind `Arc<Mutex<_>>` because two threads need them: the PTZ actor commands
/// through this driver, and the simulator's renderer reads the pose for each PTZ frame
/// ([`SimPtzDriver::mechanics_handle`]). Both advance the model to the shared clock's time before
/// using it; critical sections are a few arithmetic operations.
pub struct SimPtzDriver {
    name: String,
    mech: Arc<Mutex<PtzMechanics>>,
    clock: Box<dyn Clock>,
    limits: PtzLimits,
    home: PtzPose,
    faults: Option<(u32, InjectedFault)>,
}

impl SimPtzDriver {
    /// Default limits of the simulated dome: continuous pan, tilt −90..+30°, zoom 1..24.
    pub const DEFAULT_LIMITS: PtzLimits =
        PtzLimits { pan: PanRange::Continuous, tilt_min_deg: -90.0, tilt_max_deg: 30.0, zoom_min: 1.0, zoom_max: 24.0 };

    /// Starts a builder with default dynamics, limits, home (0°, −30°, 1x) and name "sim".
    pub fn builder(clock: impl Clock + 'static) -> SimPtzDriverBuilder {
        SimPtzDriverBuilder {
            clock: Box::new(clock),
            name: "sim".to_string(),
            dynamics: PtzDynamics::default(),
            limits: Self::DEFAULT_LIMITS,
            home: PtzPose { pan_deg: 0.0, tilt_deg: -30.0, zoom: 1.0 },
            faults: None,
        }
    }

    /// The shared mechanics, for the renderer (call `advance_to(t)` then `pose()`).
    pub fn mechanics_handle(&self) -> Arc<Mutex<PtzMechanics>> {
        Arc::clone(&self.mech)
    }

    pub fn home_pose(&self) -> PtzPose {
        self.home
    }

    /// Test hook at run time: the next `n` commands fail with `fault` (see
    /// [`SimPtzDriverBuilder::fail_next_commands`]).
    pub fn inject_faults(&mut self, n: u32, fault: InjectedFault) {
        self.faults = Some((n, fault));
    }

    /// Locks the mechanics advanced to now. A poisoned lock only means another thread panicked
    /// mid-update of plain numbers; the state is still usable, so take it rather than fail.
    fn mechanics_now(&self) -> (MutexGuard<'_, PtzMechanics>, f64) {
        let t = self.clock.now_s();
        let mut m = self.mech.lock().unwrap_or_else(|e| e.into_inner());
        m.advance_to(t);
        (m, t)
    }

    fn take_fault(&mut self, op: PtzOp) -> Result<(), DriverError> {
        let Some((n, fault)) = &mut self.faults else { return Ok(()) };
        if *n == 0 {
            return Ok(());
        }
        *n -= 1;
        Err(match fault {
            InjectedFault::Timeout { after_s } => DriverError::Timeout { op, after_s: *after_s },
            InjectedFault::Rejected { reason } => DriverError::Rejected { op, reason: reason.clone() },
        })
    }

    fn send_move(&mut self, op: PtzOp, target: PtzPose) -> Result<(), DriverError> {
        self.limits.check(op, &target)?;
        self.take_fault(op)?;
        let (mut m, t) = self.mechanics_now();
        m.command(target, t);
        Ok(())
    }
}

impl PtzDriver for SimPtzDriver {
    fn name(&self) -> &str {
        &self.name
    }

    fn limits(&self) -> PtzLimits {
        self.limits
    }

    fn move_absolute(&mut self, target: PtzPose) -> Result<(), DriverError> {
        self.send_move(PtzOp::MoveAbsolute, target)
    }

    fn stop(&mut self) -> Result<(), DriverError> {
        self.take_fault(PtzOp::Stop)?;
        let (mut m, t) = self.mechanics_now();
        m.stop(t);
        Ok(())
    }

    fn status(&mut self) -> Result<PtzStatus, DriverError> {
        let (m, t) = self.mechanics_now();
        Ok(PtzStatus { pose: m.pose(), moving: m.moving(), time_s: t })
    }

    fn home(&mut self) -> Result<(), DriverError> {
        self.send_move(PtzOp::Home, self.home)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::SimClock;

    const EPS: f64 = 1e-9;

    fn mech(p: PtzPose) -> PtzMechanics {
        match PtzMechanics::new(PtzDynamics::default(), p, 0.0) {
            Ok(m) => m,
            Err(e) => panic!("{e}"),
        }
    }

    fn pose(pan: f64, tilt: f64, zoom: f64) -> PtzPose {
        PtzPose::new(pan, tilt, zoom)
    }

    /// Runs until settled with a fixed step and returns the first time it reported not moving.
    fn settle_time(m: &mut PtzMechanics, dt: f64) -> f64 {
        let mut t = m.time_s();
        while m.moving() {
            t += dt;
            m.advance_to(t);
            assert!(t < 100.0, "never settled");
        }
        t
    }

    #[test]
    fn trapezoid_90_deg_takes_1_05_s_plus_latency() {
        let d = PtzDynamics::default();
        // 90 ≥ v²/a = 36, so trapezoid: 90/120 + 120/400 = 0.75 + 0.3.
        assert!((d.axis_move_time(90.0) - 1.05).abs() < EPS);
        // 16° < 36°: triangle, 2·sqrt(16/400) = 0.4 s.
        assert!((d.axis_move_time(16.0) - 0.4).abs() < EPS);
        let mut m = mech(pose(0.0, 0.0, 1.0));
        m.command(pose(90.0, 0.0, 1.0), 0.0);
        m.advance_to(1.19);
        assert!(m.moving());
        assert!(m.pose().pan_deg < 90.0);
        m.advance_to(1.2);
        assert!(!m.moving());
        assert_eq!(m.pose().pan_deg, 90.0);
        let expected = d.predicted_settle_time(pose(0.0, 0.0, 1.0), pose(90.0, 0.0, 1.0));
        assert!((expected - 1.2).abs() < EPS);
    }

    #[test]
    fn profile_positions_match_hand_computed_phases() {
        let mut m = mech(pose(0.0, 0.0, 1.0));
        m.command(pose(90.0, 0.0, 1.0), 0.0);
        m.advance_to(0.15); // latency: nothing yet
        assert_eq!(m.pose().pan_deg, 0.0);
        m.advance_to(0.15 + 0.3); // end of acceleration: ½·400·0.3² = 18°, at 120 °/s
        assert!((m.pose().pan_deg - 18.0).abs() < 1e-9);
        assert!((m.velocity().pan_deg_s - 120.0).abs() < 1e-9);
        m.advance_to(0.15 + 0.75); // end of cruise: 18 + 120·0.45 = 72°
        assert!((m.pose().pan_deg - 72.0).abs() < 1e-9);
        m.advance_to(0.15 + 0.9); // 0.15 s into braking: 72 + 120·0.15 − ½·400·0.15² = 85.5
        assert!((m.pose().pan_deg - 85.5).abs() < 1e-9);
    }

    #[test]
    fn result_does_not_depend_on_step_pattern() {
        let run = |dt: f64| {
            let mut m = mech(pose(10.0, -20.0, 2.0));
            m.command(pose(-60.0, 5.0, 12.0), 0.0);
            m.command(pose(100.0, -40.0, 3.0), 0.4);
            settle_time(&mut m, dt);
            m.pose()
        };
        let a = run(0.01);
        let b = run(0.037);
        assert_eq!(a, b);
        assert_eq!(a, pose(100.0, -40.0, 3.0));
    }

    #[test]
    fn never_passes_the_target_on_a_rest_to_rest_move() {
        let mut m = mech(pose(0.0, 0.0, 1.0));
        m.command(pose(0.0, -75.0, 1.0), 0.0);
        let mut t = 0.0;
        let mut prev = 0.0;
        while m.moving() {
            t += 0.005;
            m.advance_to(t);
            let tilt = m.pose().tilt_deg;
            assert!(tilt >= -75.0 && tilt <= prev + 1e-12, "tilt {tilt} at {t}");
            prev = tilt;
        }
    }

    #[test]
    fn pan_takes_the_short_way_across_the_seam() {
        let mut m = mech(pose(170.0, 0.0, 1.0));
        m.command(pose(-170.0, 0.0, 1.0), 0.0);
        let mut t = 0.0;
        while m.moving() {
            t += 0.01;
            m.advance_to(t);
            let p = m.pose().pan_deg;
            assert!(p >= 170.0 || p <= -170.0, "went the long way: {p}");
        }
        assert!((m.pose().pan_deg + 170.0).abs() < 1e-9);
        // 20° triangle: 2·sqrt(20/400) s + latency.
        assert!((t - 0.15 - 2.0 * (0.05f64).sqrt()).abs() <= 0.01 + EPS);
    }

    #[test]
    fn retarget_reversal_brakes_then_arrives() {
        let mut m = mech(pose(0.0, 0.0, 1.0));
        m.command(pose(90.0, 0.0, 1.0), 0.0);
        m.advance_to(0.65); // cruising at 120 °/s, pan = 18 + 120·0.2 = 42
        m.command(pose(40.0, 0.0, 1.0), 0.5); // takes effect at 0.65
        let t = settle_time(&mut m, 0.001);
        assert_eq!(m.pose().pan_deg, 40.0);
        // Brake 0.3 s (to 42 + 18 = 60°), then 20° back from rest: 2·sqrt(20/400) ≈ 0.447 s.
        let expect = 0.65 + 0.3 + 2.0 * (0.05f64).sqrt();
        assert!((t - expect).abs() <= 0.001 + 1e-9, "{t} vs {expect}");
    }

    #[test]
    fn zoom_is_log_linear() {
        let d = PtzDynamics::default();
        let mut m = mech(pose(0.0, 0.0, 1.0));
        m.command(pose(0.0, 0.0, 24.0), 0.0);
        let half = 0.15 + d.zoom_move_time(1.0, 24.0) / 2.0;
        m.advance_to(half);
        assert!((m.pose().zoom - 24f64.sqrt()).abs() < 1e-9);
        assert!((d.zoom_move_time(1.0, 24.0) - 24f64.ln() / 3.57f64.ln()).abs() < EPS);
        assert!((d.zoom_move_time(1.0, 24.0) - 2.5).abs() < 0.01);
    }

    #[test]
    fn stop_brakes_and_holds() {
        let mut m = mech(pose(0.0, 0.0, 1.0));
        m.command(pose(90.0, 0.0, 1.0), 0.0);
        m.advance_to(0.65); // 42°, 120 °/s
        m.stop(0.5); // effect at 0.65: brakes 0.3 s over 18°
        m.advance_to(0.9);
        assert!(m.moving());
        m.advance_to(0.96);
        assert!(!m.moving());
        assert_eq!(m.pose().pan_deg, 60.0);
    }

    #[test]
    fn invalid_dynamics_name_the_field() {
        let d = PtzDynamics { zoom_rate_per_s: 1.0, ..PtzDynamics::default() };
        let e = d.validate().unwrap_err();
        assert!(e.to_string().contains("zoom_rate_per_s"));
        let d = PtzDynamics { max_speed_deg_s: f64::NAN, ..PtzDynamics::default() };
        assert!(d.validate().unwrap_err().to_string().contains("max_speed_deg_s"));
    }

    #[test]
    fn dynamics_reject_unknown_toml_keys() {
        let ok = "latency_s = 0.1\nmax_speed_deg_s = 100\nmax_accel_deg_s2 = 300\nzoom_rate_per_s = 3\nsettle_tolerance_deg = 0.1\n";
        assert!(toml::from_str::<PtzDynamics>(ok).is_ok());
        let bad = format!("{ok}max_sped = 3\n");
        assert!(toml::from_str::<PtzDynamics>(&bad).is_err());
    }

    #[test]
    fn injected_faults_fail_n_commands_then_recover() {
        let clock = SimClock::new(0.0);
        let mut d = match SimPtzDriver::builder(clock.clone())
            .fail_next_commands(2, InjectedFault::Timeout { after_s: 2.0 })
            .build()
        {
            Ok(d) => d,
            Err(e) => panic!("{e}"),
        };
        let target = pose(10.0, -10.0, 2.0);
        assert_eq!(
            d.move_absolute(target),
            Err(DriverError::Timeout { op: PtzOp::MoveAbsolute, after_s: 2.0 })
        );
        // Out of range does not use up a fault.
        assert!(matches!(d.move_absolute(pose(0.0, 80.0, 1.0)), Err(DriverError::OutOfRange { .. })));
        assert_eq!(d.stop(), Err(DriverError::Timeout { op: PtzOp::Stop, after_s: 2.0 }));
        assert!(matches!(d.status(), Ok(PtzStatus { moving: false, .. })));
        assert_eq!(d.move_absolute(target), Ok(()));
        d.inject_faults(1, InjectedFault::Rejected { reason: "busy".into() });
        let e = d.home().unwrap_err();
        assert_eq!(e.to_string(), "PTZ home: rejected by the camera: busy");
        clock.advance(5.0);
        let s = d.status().unwrap();
        assert_eq!(s.pose, target);
        assert_eq!(s.time_s, 5.0);
    }

    #[test]
    fn renderer_handle_sees_driver_moves() {
        let clock = SimClock::new(0.0);
        let mut d = SimPtzDriver::builder(clock.clone()).build().unwrap();
        let h = d.mechanics_handle();
        d.move_absolute(pose(30.0, -30.0, 1.0)).unwrap();
        clock.set(3.0);
        let mut m = h.lock().unwrap();
        m.advance_to(clock.now_s());
        assert_eq!(m.pose().pan_deg, 30.0);
    }
}
