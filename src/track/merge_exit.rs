//! Whether a track came out of a merge on another object.
//!
//! When two objects' blobs merge in the omni view (a van overtakes a car, a motorcycle passes a
//! walker) the track that held the merged blob comes out of it on whichever piece its prediction
//! points at, and that is often the other object. Its class votes and PTZ votes then describe
//! two objects. Road users do not change their size by half or their speed threefold within a
//! second, so the check remembers a track's box area and speed from before the merge (or a gap
//! of missed frames) and compares them with those of what the track holds after it.
//!
//! The tracker runs it only on tracks armed with [`super::tracker::Tracker::watch_merges`]; the
//! omni pipeline arms a track once its class is decided (it has left the region). Run on every
//! track it split many tracks on their own object inside the region, where an object's size
//! changes most and its votes are still being counted (README, "Shipped: the same split, only
//! after a track's class is decided").

use crate::geom::Point2;
use serde::{Deserialize, Serialize};

/// The thresholds of the check (area ratios, a speed ratio, windows in frames).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MergeCheck {
    /// A merge begins when the matched box is this many times the remembered area (0: off).
    pub onset_area_ratio: f64,
    /// Missed frames in a row that count as a gap to check after, like a merge (0: only merges).
    pub gap_frames: u32,
    /// After the merge, a mean area this many times the remembered one, or under its inverse,
    /// is another object.
    pub size_ratio: f64,
    /// After the merge, a speed this many times the remembered one, or under its inverse, is
    /// another object (0: size only); the faster of the two at least `min_speed_px`.
    pub speed_ratio: f64,
    /// Below this speed (px per frame) both before and after, speeds are noise and not compared.
    pub min_speed_px: f64,
    /// Frames after the merge over which the area and speed are measured.
    pub window: usize,
    /// A merge longer than this is not judged: the object itself may have changed (it came
    /// nearer the camera and grew).
    pub max_merge_frames: u32,
}

impl MergeCheck {
    /// The tracker's split (`TrackerConfig::split_on_merge_exit`): a merge is a box 1.8 times
    /// the remembered area, or two missed frames in a row (a track that coasts out of view of
    /// its object and takes the next blob on its path), and what comes out of it is another
    /// object when its mean area over 8 frames is over 2.2 times the remembered one or under
    /// its inverse. Speed is not tested: a fourfold speed test gave one wrong answer fewer and
    /// one system answer fewer on the dense sets, and would split a vehicle that stops just after
    /// a merge (README).
    pub const SPLIT: MergeCheck = MergeCheck { onset_area_ratio: 1.8, gap_frames: 2, size_ratio: 2.2, speed_ratio: 0.0, min_speed_px: 0.6, window: 8, max_merge_frames: 25 };
    /// No check.
    pub const OFF: MergeCheck = MergeCheck { onset_area_ratio: 0.0, ..MergeCheck::SPLIT };

    /// Whether the check runs at all.
    pub fn is_on(&self) -> bool {
        self.onset_area_ratio > 0.0
    }

    /// Range problems, as (field, problem).
    pub fn problem(&self) -> Option<(&'static str, &'static str)> {
        if !(self.onset_area_ratio == 0.0 || (self.onset_area_ratio.is_finite() && self.onset_area_ratio > 1.0)) {
            return Some(("onset_area_ratio", "must be 0 (off) or > 1"));
        }
        if !(self.size_ratio.is_finite() && self.size_ratio > 1.0) {
            return Some(("size_ratio", "must be > 1"));
        }
        if !(self.speed_ratio == 0.0 || (self.speed_ratio.is_finite() && self.speed_ratio > 1.0)) {
            return Some(("speed_ratio", "must be 0 (off) or > 1"));
        }
        if !(self.min_speed_px.is_finite() && self.min_speed_px >= 0.0) {
            return Some(("min_speed_px", "must be finite and ≥ 0"));
        }
        if self.window == 0 {
            return Some(("window", "must be ≥ 1"));
        }
        None
    }
}

/// The shipped split, so that a config file setting one field keeps the others.
impl Default for MergeCheck {
    fn default() -> Self {
        MergeCheck::SPLIT
    }
}

/// Where a track is in the check.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
enum Phase {
    #[default]
    Normal,
    /// Inside a merge for `frames` frames; the largest area in it.
    Merged { frames: u32, peak: f64 },
    /// Measuring what came out: frames so far, their summed area, the first centroid.
    After { n: usize, area_sum: f64, start: Point2 },
}

/// What one track needs for [`MergeCheck`].
#[derive(Debug, Clone, Default)]
pub struct MergeWatch {
    /// Exponential mean of the box area outside merges (0: nothing seen yet).
    area: f64,
    /// Filtered speed (px/frame) on the last frame outside merges.
    speed: f64,
    phase: Phase,
}

/// Rate of the remembered area's exponential mean.
const AREA_ALPHA: f64 = 0.3;
/// A merge ends when the box is under this share of the largest merged box.
const MERGE_EXIT_SHARE: f64 = 0.75;

impl MergeWatch {
    /// A watch that remembers the object as it is now (box area, speed), so that a track armed
    /// while it coasts compares its next match with the object it held, not with that match.
    pub fn remembering(area: f64, speed: f64) -> MergeWatch {
        let known = area.is_finite() && area > 0.0 && speed.is_finite();
        if known {
            MergeWatch { area, speed, phase: Phase::Normal }
        } else {
            MergeWatch::default()
        }
    }

    /// One matched frame of the track: its box area and measured centroid, its filtered speed
    /// and how many frames it had missed before this one. True when it came out of a merge on
    /// another object; the watch then starts afresh.
    pub fn observe(&mut self, check: &MergeCheck, area: f64, centroid: Point2, speed: f64, missed: u32) -> bool {
        if !(check.is_on() && area.is_finite() && area > 0.0) {
            return false;
        }
        if self.area <= 0.0 {
            self.area = area;
            self.speed = speed;
            return false;
        }
        let merged = area >= check.onset_area_ratio * self.area;
        match self.phase {
            Phase::Normal if merged => self.phase = Phase::Merged { frames: 1, peak: area },
            Phase::Normal if check.gap_frames > 0 && missed >= check.gap_frames => self.phase = Phase::After { n: 1, area_sum: area, start: centroid },
            Phase::Normal => {
                self.area += AREA_ALPHA * (area - self.area);
                self.speed = speed;
            }
            // Out of the merge once the box shrinks well below the merged one: what is left may
            // itself be larger than the object before (a van after a car).
            Phase::Merged { frames, peak } if merged && area >= MERGE_EXIT_SHARE * peak => {
                if frames >= check.max_merge_frames {
                    *self = MergeWatch { area, speed, phase: Phase::Normal };
                } else {
                    self.phase = Phase::Merged { frames: frames + 1, peak: peak.max(area) };
                }
            }
            Phase::Merged { .. } => self.phase = Phase::After { n: 1, area_sum: area, start: centroid },
            Phase::After { n, area_sum, start } => {
                let (n, area_sum) = (n + 1, area_sum + area);
                if n < check.window + 1 {
                    self.phase = Phase::After { n, area_sum, start };
                    return false;
                }
                let mean_area = area_sum / n as f64;
                let after_speed = start.dist(centroid) / (n - 1) as f64;
                let r = mean_area / self.area;
                let other_size = r > check.size_ratio || r < 1.0 / check.size_ratio;
                let (lo, hi) = (self.speed.min(after_speed), self.speed.max(after_speed));
                let other_speed = check.speed_ratio > 0.0 && hi >= check.min_speed_px && hi > check.speed_ratio * lo;
                if other_size || other_speed {
                    *self = MergeWatch::default();
                    return true;
                }
                *self = MergeWatch { area: mean_area, speed, phase: Phase::Normal };
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ON: MergeCheck = MergeCheck { gap_frames: 2, speed_ratio: 3.0, size_ratio: 1.6, ..MergeCheck::SPLIT };

    /// Feeds 20 frames of one object, `merged` frames of a blob four times its size, then
    /// 30 frames of (area, speed); returns the frames (from the first after) that split.
    fn run(check: &MergeCheck, merged: usize, after_area: f64, after_speed: f64) -> Vec<usize> {
        let mut w = MergeWatch::default();
        let mut x = 0.0;
        for _ in 0..20 {
            x += 4.0;
            assert!(!w.observe(check, 500.0, Point2::new(x, 0.0), 4.0, 0));
        }
        for _ in 0..merged {
            x += 4.0;
            assert!(!w.observe(check, 2000.0, Point2::new(x, 0.0), 4.0, 0));
        }
        (0..30)
            .filter(|_| {
                x += after_speed;
                w.observe(check, after_area, Point2::new(x, 0.0), after_speed, 0)
            })
            .collect()
    }

    #[test]
    fn a_track_that_comes_out_of_a_merge_on_another_object_is_found_once() {
        // The same object again: no split.
        assert!(run(&ON, 6, 520.0, 4.0).is_empty());
        // A van twice the car's size, or a walker at a tenth of the motorcycle's speed, once the
        // window after the merge is full.
        assert_eq!(run(&ON, 6, 1000.0, 4.0), vec![8]);
        assert_eq!(run(&ON, 6, 500.0, 0.4), vec![8]);
        // A merge longer than `max_merge_frames` is not judged; nor is anything when off.
        assert!(run(&ON, 40, 1000.0, 4.0).is_empty());
        assert!(run(&MergeCheck::OFF, 6, 1000.0, 0.4).is_empty());
    }

    #[test]
    fn a_gap_of_missed_frames_is_checked_like_a_merge() {
        let mut w = MergeWatch::default();
        for k in 0..20 {
            assert!(!w.observe(&ON, 500.0, Point2::new(4.0 * k as f64, 0.0), 4.0, 0));
        }
        let hits: Vec<usize> = (0..20).filter(|&k| w.observe(&ON, 200.0, Point2::new(200.0 + 0.3 * k as f64, 0.0), 0.3, if k == 0 { 3 } else { 0 })).collect();
        assert_eq!(hits, vec![8]);
    }

    #[test]
    fn bad_thresholds_are_named() {
        assert_eq!(MergeCheck { onset_area_ratio: 0.5, ..ON }.problem().map(|p| p.0), Some("onset_area_ratio"));
        assert_eq!(MergeCheck { size_ratio: f64::NAN, ..ON }.problem().map(|p| p.0), Some("size_ratio"));
        assert_eq!(MergeCheck { window: 0, ..ON }.problem().map(|p| p.0), Some("window"));
        assert_eq!(ON.problem(), None);
    }
}
