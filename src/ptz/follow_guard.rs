//! Whether a followed omni track is still on the object the follow started on.
//!
//! The PTZ follows a *track*, and the omni tracker sometimes hands a track to another object
//! when two blobs merge and split. The camera then follows the wrong object under the first
//! one's label. Two signs give such a switch away on a road, from the track alone:
//! - **speed**: a pedestrian track that moves on the ground faster than anyone walks or runs
//!   has taken a passing vehicle (needs the PTZ's height to turn the LUT's ground track into
//!   metres);
//! - **heading**: a track whose direction of motion turns round has taken an object coming the
//!   other way. Road users do not reverse within a crossing; two walkers meeting head-on, or a
//!   walker crossing a car, is exactly where the tracker swaps identities.
//!
//! [`FollowGuard`] keeps the short windows both checks need, per followed track. The omni
//! tracker runs the same heading test on every track ([`crate::track::heading`]) and splits a
//! track that turns round, on the same velocities and windows but only for tracks at least
//! 0.6 px/frame fast; the guard's 0.3 also sees a followed walker's slower turn, and the speed
//! check is the guard's alone.

use crate::geom::Point2;
use crate::track::heading::{HeadingCheck, HeadingWindow};
use std::collections::{BTreeMap, VecDeque};

/// Settings of the two checks (documented with their measurements on
/// [`crate::ptz::pipeline::PtzLoopConfig`], where they live).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowGuardConfig {
    /// Largest median ground speed of a followed pedestrian, m/s (0: off).
    pub pedestrian_max_speed_m_s: f64,
    /// Omni frames of that median.
    pub speed_window: usize,
    /// Omni frames of the recent mean velocity compared with the older one (0: heading check off).
    pub reversal_window: usize,
    /// Omni frames of the older mean velocity, just before the recent window.
    pub reversal_history: usize,
    /// The heading has turned round when the cosine between the recent and the older mean
    /// velocity is below this.
    pub reversal_cos: f64,
    /// Both means must be at least this fast (omni px per frame): a slow or far object's
    /// velocity is mostly noise, and its direction means nothing.
    pub reversal_min_speed_px: f64,
    /// The heading check of a new follow starts from its track's velocities before the follow
    /// (the last `reversal_window + reversal_history` omni frames): a track that turned round
    /// onto another walker just before its class was decided is seen within the follow's first
    /// frames instead of never.
    pub reversal_prehistory: bool,
}

/// Why a follow should end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Switched {
    /// A pedestrian track at vehicle speed.
    TooFast,
    /// The track's heading turned round.
    Reversed,
}

impl Switched {
    /// The reason published with the end of the follow.
    pub fn reason(self) -> &'static str {
        match self {
            Switched::TooFast => "the track moves faster than a pedestrian: it switched to another object",
            Switched::Reversed => "the track turned round: it switched to an object coming the other way",
        }
    }
}

/// The windows of one followed track (module docs).
#[derive(Debug, Clone, Default)]
pub struct FollowGuard {
    track: Option<u64>,
    speeds_m_s: VecDeque<f64>,
    heading: HeadingWindow,
    /// Every live track's latest Kalman velocities (`reversal_prehistory`), oldest first.
    history: BTreeMap<u64, VecDeque<Point2>>,
}

impl FollowGuard {
    /// One omni frame of every live track (`id`, Kalman velocity), before [`Self::observe`]:
    /// the history a new follow's heading check starts from (`reversal_prehistory`).
    pub fn remember(&mut self, cfg: &FollowGuardConfig, tracks: &[(u64, Point2)]) {
        if !cfg.reversal_prehistory || cfg.reversal_window == 0 {
            return;
        }
        let cap = cfg.reversal_window + cfg.reversal_history;
        for &(id, v) in tracks {
            push_bounded(self.history.entry(id).or_default(), v, cap);
        }
        if self.history.len() > tracks.len() {
            self.history.retain(|id, _| tracks.iter().any(|t| t.0 == *id));
        }
    }

    /// One omni frame of the followed track `track_id`: its Kalman velocity (omni px/frame) and,
    /// when known, its ground speed (m/s; `None` without the PTZ's height or a ground point).
    /// `pedestrian`: the follow's target class is pedestrian (the speed check applies).
    /// Returns the switch seen, if any; the windows then restart.
    pub fn observe(&mut self, cfg: &FollowGuardConfig, track_id: u64, pedestrian: bool, velocity_px: Point2, ground_speed_m_s: Option<f64>) -> Option<Switched> {
        let mut turned_before = false;
        if self.track != Some(track_id) {
            let history = std::mem::take(&mut self.history);
            *self = Self { track: Some(track_id), ..Self::default() };
            // The velocities before this frame (its own is the last one remembered).
            if let Some(past) = history.get(&track_id) {
                for &v in past.iter().take(past.len().saturating_sub(1)) {
                    turned_before |= self.reversed(cfg, v).is_some();
                }
            }
            self.history = history;
        }
        let switched = self.too_fast(cfg, pedestrian, ground_speed_m_s).or_else(|| self.reversed(cfg, velocity_px)).or(turned_before.then_some(Switched::Reversed));
        if switched.is_some() {
            self.speeds_m_s.clear();
            self.heading.clear();
        }
        switched
    }

    fn too_fast(&mut self, cfg: &FollowGuardConfig, pedestrian: bool, speed: Option<f64>) -> Option<Switched> {
        let (true, Some(s)) = (pedestrian && cfg.pedestrian_max_speed_m_s > 0.0 && cfg.speed_window > 0, speed) else { return None };
        push_bounded(&mut self.speeds_m_s, s, cfg.speed_window);
        (self.speeds_m_s.len() == cfg.speed_window && upper_median(&self.speeds_m_s) > cfg.pedestrian_max_speed_m_s).then_some(Switched::TooFast)
    }

    fn reversed(&mut self, cfg: &FollowGuardConfig, v: Point2) -> Option<Switched> {
        // The road check's speed tests stay off: the guard has its own ground-speed check.
        let check = HeadingCheck { recent: cfg.reversal_window, older: cfg.reversal_history, cos: cfg.reversal_cos, min_speed_px: cfg.reversal_min_speed_px, ..HeadingCheck::ROAD };
        self.heading.observe(&check, v).then_some(Switched::Reversed)
    }
}

fn push_bounded<T>(q: &mut VecDeque<T>, v: T, cap: usize) {
    if q.len() == cap {
        q.pop_front();
    }
    q.push_back(v);
}

/// Median of a non-empty window (the upper one of an even count).
fn upper_median(v: &VecDeque<f64>) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().collect();
    s.sort_unstable_by(f64::total_cmp);
    s[s.len() / 2]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> FollowGuardConfig {
        FollowGuardConfig { pedestrian_max_speed_m_s: 7.0, speed_window: 16, reversal_window: 12, reversal_history: 24, reversal_cos: -0.3, reversal_min_speed_px: 0.3, reversal_prehistory: false }
    }

    /// Feeds `n` frames of velocity `v(k)` and returns the first frame a switch is seen.
    fn first_switch(guard: &mut FollowGuard, n: usize, v: impl Fn(usize) -> Point2) -> Option<(usize, Switched)> {
        (0..n).find_map(|k| guard.observe(&cfg(), 7, true, v(k), Some(1.5)).map(|s| (k, s)))
    }

    #[test]
    fn a_track_that_turns_round_is_seen_once_the_recent_mean_has_turned() {
        let mut g = FollowGuard::default();
        // Walks right at 1 px/frame with ±0.5 jitter, then left from frame 60.
        let v = |k: usize| Point2::new(if k < 60 { 1.0 } else { -1.0 } + if k.is_multiple_of(2) { 0.5 } else { -0.5 }, 0.1);
        let (k, s) = first_switch(&mut g, 120, v).expect("a reversal");
        assert_eq!(s, Switched::Reversed);
        // The recent 12-frame mean slows through zero as it turns; it is fast enough again
        // (0.3 px/frame), pointing back, once 8 of its frames point left (x = (4 − 8)/12):
        // frame 67. The older window still points right.
        assert_eq!(k, 67);
    }

    #[test]
    fn a_walker_keeps_being_followed_however_its_velocity_jitters_or_slows() {
        let mut g = FollowGuard::default();
        // Straight, with jitter larger than the speed on single frames; then standing (noise only).
        let v = |k: usize| {
            let j = [1.5, -1.3, 0.6, -0.4][k % 4];
            if k < 200 { Point2::new(0.8 + j, j) } else { Point2::new(j * 0.2, -j * 0.2) }
        };
        assert_eq!(first_switch(&mut g, 400, v), None);
        // Turning by 90° is not a reversal either.
        let mut g = FollowGuard::default();
        assert_eq!(first_switch(&mut g, 200, |k| if k < 100 { Point2::new(1.0, 0.0) } else { Point2::new(0.0, 1.0) }), None);
    }

    #[test]
    fn the_windows_restart_for_a_new_track_and_the_checks_can_be_off() {
        let mut g = FollowGuard::default();
        for _ in 0..40 {
            assert_eq!(g.observe(&cfg(), 7, true, Point2::new(1.0, 0.0), Some(1.5)), None);
        }
        // Another track going the other way is a new follow, not a reversal.
        for _ in 0..40 {
            assert_eq!(g.observe(&cfg(), 8, true, Point2::new(-1.0, 0.0), Some(1.5)), None);
        }
        let off = FollowGuardConfig { reversal_window: 0, pedestrian_max_speed_m_s: 0.0, ..cfg() };
        let mut g = FollowGuard::default();
        for k in 0..100 {
            let v = Point2::new(if k < 50 { 1.0 } else { -1.0 }, 0.0);
            assert_eq!(g.observe(&off, 7, true, v, Some(20.0)), None);
        }
    }

    #[test]
    fn a_pedestrian_at_car_speed_is_seen_when_the_median_passes_the_limit() {
        let mut g = FollowGuard::default();
        let mut seen = None;
        for k in 0..40 {
            let speed = if k < 20 { 1.5 } else { 15.0 };
            if let Some(s) = g.observe(&cfg(), 7, true, Point2::new(1.0, 0.0), Some(speed)) {
                seen = Some((k, s));
                break;
            }
        }
        // The upper median of 16 passes 7 m/s with 8 fast frames: frame 27.
        assert_eq!(seen, Some((27, Switched::TooFast)));
        // Not for a car target, and not without a ground speed.
        let mut g = FollowGuard::default();
        assert!((0..40).all(|_| g.observe(&cfg(), 7, false, Point2::new(1.0, 0.0), Some(15.0)).is_none()));
        assert!((0..40).all(|_| g.observe(&cfg(), 7, true, Point2::new(1.0, 0.0), None).is_none()));
    }

    #[test]
    fn a_follow_on_a_track_that_turned_round_just_before_is_ended_with_the_prehistory() {
        // Track 7 walked right for 30 frames, then (the tracker handing it to a walker coming
        // the other way) left; its follow begins at frame 36.
        let v = |k: usize| Point2::new(if k < 30 { 0.8 } else { -0.8 }, 0.0);
        let run = |prehistory: bool| {
            let cfg = FollowGuardConfig { reversal_prehistory: prehistory, ..cfg() };
            let mut g = FollowGuard::default();
            for k in 0..36 {
                g.remember(&cfg, &[(7, v(k)), (8, Point2::new(1.0, 0.0))]);
            }
            (36..100).find_map(|k| {
                g.remember(&cfg, &[(7, v(k)), (8, Point2::new(1.0, 0.0))]);
                g.observe(&cfg, 7, true, v(k), Some(1.5)).map(|s| (k, s))
            })
        };
        // The older window goes right; the recent 12-frame mean goes left fast enough (0.3
        // px/frame) once 9 of its frames do: frame 38, two frames into the follow.
        assert_eq!(run(true), Some((38, Switched::Reversed)));
        assert_eq!(run(false), None, "the follow's own frames all go left");
        // A track that never turned is not ended, history or not.
        let cfg = FollowGuardConfig { reversal_prehistory: true, ..cfg() };
        let mut g = FollowGuard::default();
        for _ in 0..40 {
            g.remember(&cfg, &[(8, Point2::new(1.0, 0.0))]);
        }
        assert_eq!(g.observe(&cfg, 8, true, Point2::new(1.0, 0.0), Some(1.5)), None);
    }
}
