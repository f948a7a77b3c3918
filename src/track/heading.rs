//! Whether a track's direction of motion has turned round.
//!
//! Road users do not reverse within a crossing. A track whose mean velocity over its last few
//! frames points back against its mean over the frames before has almost always been handed to
//! an object coming the other way: two walkers meeting head-on, or a walker and a car, merge in
//! the omni view and the tracker comes out of the merge on the wrong one. Nor do they speed up
//! fourfold: a walker's track that does has been carried off by a passing vehicle (the tracker's
//! `speed_up_ratio`); nor does a vehicle slow to a fifth of its speed while crossing the view:
//! its track was left on a walker it passed (`slow_down_ratio`). Used by the tracker (to split
//! such a track) and by the PTZ follow guard (to end a follow).

use crate::geom::Point2;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// The reversal test (windows in frames, a cosine and a speed floor) and the speed tests.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HeadingCheck {
    /// Frames of the recent mean velocity (0: the check is off).
    pub recent: usize,
    /// Frames of the older mean velocity, just before the recent window.
    pub older: usize,
    /// The heading has turned round when the cosine between the recent and the older mean is
    /// below this.
    pub cos: f64,
    /// Both means must be at least this fast (px per frame): a slow or far object's velocity is
    /// mostly noise, and its direction means nothing.
    pub min_speed_px: f64,
    /// Also switched when one mean is more than this many times as fast as the other, the
    /// faster at least `min_speed_px` (0: off): a walker's track on a car, or the reverse. Off
    /// everywhere: as a tracker split, 3 raised the hybrid answers right among objects with a PTZ
    /// vote (seeds 201–204: 169 / 171 against 179 / 187; held out 205–208: 162 / 173 against
    /// 171 / 186) by splitting tracks rather than by finding switches. On seed 201, 20 of its
    /// 63 splits were on the same object (1 of 32 without it), and IDF1 fell from 0.541 to
    /// 0.522 (README).
    pub speed_ratio: f64,
    /// Also switched when the recent mean is more than this many times as fast as the older
    /// one, and at least `min_speed_px` (0: off): a walker's track gone onto a passing vehicle.
    /// One way only, unlike `speed_ratio`: a road user does not speed up fourfold within a
    /// crossing, but a track slows down whenever its blob merges and the Kalman filter coasts.
    /// As the tracker's split, 4 (the default) raised the system answers right on seeds
    /// 201–204 from 234 to 238 and on the held-out 205–208 from 216 to 219 (README).
    pub speed_up_ratio: f64,
    /// Also switched when the older mean is more than this many times as fast as the recent
    /// one, the older at least `slow_down_min_px` (0: off): a vehicle's track left on a walker
    /// it passed (dense seed 220: a car's track, classified "car", walked on with a pedestrian
    /// for 20 s). Unlike `speed_ratio` (both ways from `min_speed_px`), the floor is a
    /// vehicle's speed, so a walker who stops at the kerb keeps its track. As the tracker's
    /// split, 5 at 2 px/frame (the default; chosen before the runs, not tuned) gave, over the
    /// 56 runs of `hybrid_diag`, 3 fewer wrong hybrid answers and 2 fewer objects to the wrong
    /// SVM in dense traffic with the same system answers, and 2 more system answers in sparse
    /// traffic (README).
    pub slow_down_ratio: f64,
    /// The older mean's floor for `slow_down_ratio` (px per frame).
    pub slow_down_min_px: f64,
}

impl HeadingCheck {
    /// The windows and thresholds chosen for the PTZ follow guard on the simulated site's follow
    /// traces (documented on `PtzLoopConfig::follow_reversal_window`), switched on.
    pub const ROAD: HeadingCheck = HeadingCheck { recent: 12, older: 24, cos: -0.3, min_speed_px: 0.3, speed_ratio: 0.0, speed_up_ratio: 0.0, slow_down_ratio: 0.0, slow_down_min_px: 0.0 };
    /// The omni tracker's split (`TrackerConfig::split_on_reversal`): the road check for tracks
    /// at least 0.6 px/frame fast, a fourfold speed-up, and a fivefold slow-down from
    /// 2 px/frame. On every track, not only a followed one, the slow ones' turns are more
    /// often noise than a switch: with 0.3, seeds 201–204
    /// gave 173 right hybrid answers and held-out seeds 205–208 gave 162; with 0.6, 179 and 171
    /// (README, before the speed-up test).
    pub const SPLIT: HeadingCheck = HeadingCheck { min_speed_px: 0.6, speed_up_ratio: 4.0, slow_down_ratio: 5.0, slow_down_min_px: 2.0, ..HeadingCheck::ROAD };
    /// No check.
    pub const OFF: HeadingCheck = HeadingCheck { recent: 0, ..HeadingCheck::ROAD };

    /// Whether the check runs at all.
    pub fn is_on(&self) -> bool {
        self.recent > 0 && self.older > 0
    }

    /// Range problems, as (field, problem).
    pub fn problem(&self) -> Option<(&'static str, &'static str)> {
        if self.recent > 0 && self.older == 0 {
            return Some(("older", "must be ≥ 1 when the check is on"));
        }
        if !(self.cos >= -1.0 && self.cos <= 1.0) {
            return Some(("cos", "must be in [−1, 1]"));
        }
        if !(self.min_speed_px.is_finite() && self.min_speed_px >= 0.0) {
            return Some(("min_speed_px", "must be finite and ≥ 0"));
        }
        if !(self.speed_ratio == 0.0 || (self.speed_ratio.is_finite() && self.speed_ratio > 1.0)) {
            return Some(("speed_ratio", "must be 0 (off) or > 1"));
        }
        if !(self.speed_up_ratio == 0.0 || (self.speed_up_ratio.is_finite() && self.speed_up_ratio > 1.0)) {
            return Some(("speed_up_ratio", "must be 0 (off) or > 1"));
        }
        if !(self.slow_down_ratio == 0.0 || (self.slow_down_ratio.is_finite() && self.slow_down_ratio > 1.0)) {
            return Some(("slow_down_ratio", "must be 0 (off) or > 1"));
        }
        if !(self.slow_down_min_px.is_finite() && self.slow_down_min_px >= 0.0) {
            return Some(("slow_down_min_px", "must be finite and ≥ 0"));
        }
        None
    }
}

impl Default for HeadingCheck {
    /// [`HeadingCheck::SPLIT`]: a file that sets one field keeps the others.
    fn default() -> Self {
        HeadingCheck::SPLIT
    }
}

/// The velocities one track needs for [`HeadingCheck`].
#[derive(Debug, Clone, Default)]
pub struct HeadingWindow {
    velocities: VecDeque<Point2>,
}

impl HeadingWindow {
    /// Adds one frame's velocity; true when the heading has turned round. The window is then
    /// emptied, so one turn is reported once.
    pub fn observe(&mut self, check: &HeadingCheck, v: Point2) -> bool {
        if !check.is_on() {
            return false;
        }
        let cap = check.recent + check.older;
        if self.velocities.len() == cap {
            self.velocities.pop_front();
        }
        self.velocities.push_back(v);
        if self.velocities.len() < cap {
            return false;
        }
        let old = mean(self.velocities.iter().take(check.older));
        let new = mean(self.velocities.iter().skip(check.older));
        let (a, b) = (old.x.hypot(old.y), new.x.hypot(new.y));
        let jumped = check.speed_ratio > 0.0 && a.max(b) >= check.min_speed_px && a.max(b) > check.speed_ratio * a.min(b);
        let sped_up = check.speed_up_ratio > 0.0 && b >= check.min_speed_px && b > check.speed_up_ratio * a;
        let slowed = check.slow_down_ratio > 0.0 && a >= check.slow_down_min_px.max(1e-9) && a > check.slow_down_ratio * b;
        let slow = a < check.min_speed_px || b < check.min_speed_px || a < 1e-9 || b < 1e-9;
        let turned = jumped || sped_up || slowed || (!slow && (old.x * new.x + old.y * new.y) / (a * b) < check.cos);
        if turned {
            self.velocities.clear();
        }
        turned
    }

    /// Forgets the velocities (a new track, or the checks restart).
    pub fn clear(&mut self) {
        self.velocities.clear();
    }
}

/// Mean of a non-empty run of velocities.
fn mean<'a>(v: impl Iterator<Item = &'a Point2>) -> Point2 {
    let (sx, sy, n) = v.fold((0.0, 0.0, 0usize), |(x, y, n), p| (x + p.x, y + p.y, n + 1));
    Point2::new(sx / n.max(1) as f64, sy / n.max(1) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    const CHECK: HeadingCheck = HeadingCheck::ROAD;

    #[test]
    fn a_turn_is_reported_once_and_a_slow_or_sideways_track_never() {
        let mut w = HeadingWindow::default();
        let turns: Vec<usize> = (0..200).filter(|&k| w.observe(&CHECK, Point2::new(if k < 60 { 2.0 } else { -2.0 }, 0.0))).collect();
        // The recent mean passes −0.3 of the older once 7 of its 12 frames point back.
        assert_eq!(turns, vec![66]);
        let mut w = HeadingWindow::default();
        assert!(!(0..200).any(|k| w.observe(&CHECK, Point2::new(if k < 60 { 0.2 } else { -0.2 }, 0.0))));
        let mut w = HeadingWindow::default();
        assert!(!(0..200).any(|k| w.observe(&CHECK, if k < 60 { Point2::new(1.0, 0.0) } else { Point2::new(0.0, 1.0) })));
        let mut w = HeadingWindow::default();
        assert!(!(0..200).any(|k| w.observe(&HeadingCheck::OFF, Point2::new(if k < 60 { 2.0 } else { -2.0 }, 0.0))));
        assert!(HeadingCheck { older: 0, ..CHECK }.problem().is_some());
        assert!(HeadingCheck { cos: f64::NAN, ..CHECK }.problem().is_some());
        assert_eq!(CHECK.problem(), None);
    }

    #[test]
    fn a_speed_jump_is_a_switch_only_when_asked() {
        let jumps = |check: &HeadingCheck, after: f64| {
            let mut w = HeadingWindow::default();
            (0..200).filter(|&k| w.observe(check, Point2::new(if k < 60 { 0.8 } else { after }, 0.0))).collect::<Vec<usize>>()
        };
        let check = HeadingCheck { speed_ratio: 3.0, ..CHECK };
        // A walker's track (0.8 px/frame) goes on at 6 px/frame the same way: once 4 of the
        // recent 12 frames are fast, their mean is over 3 × 0.8.
        assert_eq!(jumps(&check, 6.0), vec![63]);
        assert!(jumps(&CHECK, 6.0).is_empty(), "off in the road check");
        assert!(jumps(&check, 1.2).is_empty(), "speeding up by half is no jump");
        assert!(HeadingCheck { speed_ratio: 0.5, ..CHECK }.problem().is_some());
    }

    /// The frames at which a track going `before` px/frame for 60 frames, then `after`, is
    /// found switched.
    fn splits(check: &HeadingCheck, before: f64, after: f64) -> Vec<usize> {
        let mut w = HeadingWindow::default();
        (0..200).filter(|&k| w.observe(check, Point2::new(if k < 60 { before } else { after }, 0.0))).collect()
    }

    #[test]
    fn a_speed_up_is_a_switch_one_way_only() {
        let check = HeadingCheck::SPLIT;
        // A walker's track (0.5 px/frame) goes on at 6 px/frame the same way: once 4 of the
        // recent 12 frames are fast, their mean (2.3) is over 4 × 0.5.
        assert_eq!(splits(&check, 0.5, 6.0), vec![63]);
        assert!(splits(&HeadingCheck { slow_down_ratio: 0.0, ..check }, 6.0, 0.5).is_empty(), "slowing down is no switch here");
        assert!(splits(&check, 0.5, 1.5).is_empty(), "three times as fast is no switch");
        assert!(splits(&check, 0.05, 0.5).is_empty(), "the recent mean is under the speed floor");
        assert!(splits(&HeadingCheck::ROAD, 0.5, 6.0).is_empty(), "off in the road check");
        assert!(HeadingCheck { speed_up_ratio: 1.0, ..CHECK }.problem().is_some());
    }

    #[test]
    fn a_vehicle_slowing_to_a_walk_is_a_switch_and_a_walker_stopping_is_not() {
        let check = HeadingCheck::SPLIT;
        // A car's track (4 px/frame) left on a walker (0.5 px/frame): once 11 of the recent 12
        // frames are slow, their mean (0.79) is under a fifth of 4; with 10 (1.08) it is not.
        assert_eq!(splits(&check, 4.0, 0.5), vec![70]);
        assert!(splits(&check, 1.0, 0.0).is_empty(), "a walker stopping: under the vehicle floor");
        assert!(splits(&check, 4.0, 1.0).is_empty(), "a fourfold slow-down is no switch");
        assert!(splits(&HeadingCheck::ROAD, 4.0, 0.5).is_empty(), "off in the road check");
        assert!(HeadingCheck { slow_down_ratio: 1.0, ..CHECK }.problem().is_some());
        assert!(HeadingCheck { slow_down_min_px: f64::NAN, ..CHECK }.problem().is_some());
    }
}
