//! Whether a decided omni track is still on the object its class was decided for, judged by its
//! ground speed: the PTZ's later votes for the track count only while it is.
//!
//! The omni class of a track is decided in the region; the PTZ often sees the track later, in
//! passing, after the track has left the region. If the track went over to another object on the
//! way (a motorcycle's track that passed a walker and went on with the walker, with no merge the
//! tracker could see), those votes describe the other object under the first one's class: on the
//! dense test runs four of the six wrong hybrid answers were such votes. Road users keep their
//! speed within a crossing, walkers and vehicles differ by a factor of five or more, and the
//! ground speed through the LUT does not depend on where in the fisheye the track is (its pixel
//! speed does). So a track whose ground speed has stayed outside `ratio` of its speed at the
//! decision for [`OUT_FRAMES`] omni frames in a row is *doubted*, for good: an identity once
//! lost does not come back.

use std::collections::BTreeMap;

/// Omni frames in a row a decided track's speed must stay out of range to be doubted (one
/// frame's speed can jump with its blob).
pub const OUT_FRAMES: u32 = 5;
/// Ground speeds below this (camera heights per second; about 0.1 m/s from a 6 m mount) count
/// as this, so a walker standing still is not a change of object.
pub const MIN_SPEED: f64 = 0.015;

/// One decided track's speed then and now.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Watch {
    at_decision: f64,
    /// Speed now over `at_decision`, from the last frame observed.
    ratio: Option<f64>,
    out_frames: u32,
    doubted: bool,
}

/// The speed watches of every decided track (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct IdentityWatch {
    /// `Some(r)`: doubt a track outside `1/r ..= r` of its speed at the decision; `None`: only
    /// measure (the ratios are still reported).
    ratio: Option<f64>,
    tracks: BTreeMap<u64, Watch>,
}

impl IdentityWatch {
    pub fn new(ratio: Option<f64>) -> Self {
        Self { ratio, tracks: BTreeMap::new() }
    }

    /// `track_id`'s class was decided while it moved at `speed` (ground units per second).
    pub fn decided(&mut self, track_id: u64, speed: f64) {
        self.tracks.insert(track_id, Watch { at_decision: speed, ratio: None, out_frames: 0, doubted: false });
    }

    /// Whether `track_id` has a watch (its class was decided).
    pub fn watches(&self, track_id: u64) -> bool {
        self.tracks.contains_key(&track_id)
    }

    /// `track_id`'s speed in this omni frame. Returns its speed ratio when this frame made the
    /// track doubted (once per track).
    pub fn observe(&mut self, track_id: u64, speed: f64) -> Option<f64> {
        let w = self.tracks.get_mut(&track_id)?;
        let q = speed.max(MIN_SPEED) / w.at_decision.max(MIN_SPEED);
        w.ratio = Some(q);
        let out = self.ratio.is_some_and(|r| q > r || q < 1.0 / r);
        w.out_frames = if out { w.out_frames + 1 } else { 0 };
        let newly = !w.doubted && w.out_frames >= OUT_FRAMES;
        w.doubted |= newly;
        newly.then_some(q)
    }

    /// The last speed ratio seen for `track_id` (`None`: not decided, or not observed since).
    pub fn ratio(&self, track_id: u64) -> Option<f64> {
        self.tracks.get(&track_id).and_then(|w| w.ratio)
    }

    /// Whether `track_id` is no longer trusted to be on its object.
    pub fn doubted(&self, track_id: u64) -> bool {
        self.tracks.get(&track_id).is_some_and(|w| w.doubted)
    }

    /// Forgets the oldest tracks (lowest ids) beyond `cap`.
    pub fn keep_newest(&mut self, cap: usize) {
        while self.tracks.len() > cap {
            self.tracks.pop_first();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_track_that_slows_fivefold_for_five_frames_is_doubted_for_good() {
        let mut w = IdentityWatch::new(Some(5.0));
        w.decided(7, 1.0);
        for _ in 0..OUT_FRAMES - 1 {
            assert_eq!(w.observe(7, 0.15), None);
        }
        assert!(!w.doubted(7), "four frames out of range are not enough");
        assert!((w.ratio(7).unwrap() - 0.15).abs() < 1e-12);
        assert!(w.observe(7, 0.15).is_some_and(|q| (q - 0.15).abs() < 1e-12), "reported when doubted");
        assert!(w.doubted(7));
        assert_eq!(w.observe(7, 0.15), None, "reported once");
        w.observe(7, 1.0);
        assert!(w.doubted(7), "an identity once lost does not come back");
    }

    #[test]
    fn a_frame_back_in_range_restarts_the_count_and_speeding_up_counts_too() {
        let mut w = IdentityWatch::new(Some(5.0));
        w.decided(1, 0.2);
        for _ in 0..OUT_FRAMES - 1 {
            w.observe(1, 0.02);
        }
        w.observe(1, 0.2);
        for _ in 0..OUT_FRAMES - 1 {
            w.observe(1, 0.02);
        }
        assert!(!w.doubted(1));
        w.decided(2, 0.2);
        for _ in 0..OUT_FRAMES {
            w.observe(2, 1.1);
        }
        assert!(w.doubted(2), "5.5 times faster");
        w.decided(3, 0.2);
        for _ in 0..OUT_FRAMES {
            w.observe(3, 0.99);
        }
        assert!(!w.doubted(3), "4.95 times is inside");
    }

    #[test]
    fn a_standing_walker_is_not_doubted_and_undecided_or_measuring_watches_never_are() {
        let mut w = IdentityWatch::new(Some(5.0));
        w.decided(1, 0.0);
        for _ in 0..10 {
            w.observe(1, 0.01);
        }
        assert!(!w.doubted(1), "both under the floor");
        for _ in 0..10 {
            w.observe(9, 0.0);
        }
        assert!(!w.doubted(9) && w.ratio(9).is_none() && !w.watches(9));
        let mut m = IdentityWatch::new(None);
        m.decided(1, 1.0);
        for _ in 0..10 {
            m.observe(1, 0.01);
        }
        assert!(!m.doubted(1));
        assert!(m.ratio(1).is_some_and(|q| q < 0.02));
    }

    #[test]
    fn the_oldest_watches_are_forgotten_beyond_the_cap() {
        let mut w = IdentityWatch::new(Some(5.0));
        for id in 0..10 {
            w.decided(id, 1.0);
        }
        w.keep_newest(4);
        assert!(!w.watches(5) && w.watches(6) && w.watches(9));
    }
}
