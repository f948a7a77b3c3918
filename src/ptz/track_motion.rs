//! A velocity for each live omni track that a blob's jumps do not throw: the component-wise
//! median of its last centroid steps.
//!
//! The Kalman velocity of a track reacts to every jump of its blob's centroid (a merge, a
//! split, a leg swinging out), and a lead multiplies it by the time it predicts ahead: seed 202
//! started a pedestrian follow on a Kalman velocity of (4.9, −7.0) px/frame, about six times the
//! walker's, and the delay-aware lead sent the camera 110° the wrong way. A median over the last
//! steps ignores such jumps and lags a steady walker by nothing.

use crate::geom::Point2;
use crate::omni::pipeline::OmniFrame;
use std::collections::{BTreeMap, VecDeque};

/// Per-track centroid steps (module docs).
#[derive(Debug, Clone)]
pub struct TrackMotion {
    window: usize,
    tracks: BTreeMap<u64, (Point2, VecDeque<Point2>)>,
}

impl TrackMotion {
    /// Keeps the last `window` steps (omni frames) per track.
    pub fn new(window: usize) -> Self {
        Self { window: window.max(1), tracks: BTreeMap::new() }
    }

    /// One omni frame: a step for every live track; tracks no longer live are forgotten.
    pub fn observe(&mut self, frame: &OmniFrame) {
        let window = self.window;
        for t in &frame.tracks {
            let c = t.centroid;
            match self.tracks.get_mut(&t.id) {
                None => {
                    self.tracks.insert(t.id, (c, VecDeque::new()));
                }
                Some((last, steps)) => {
                    if steps.len() == window {
                        steps.pop_front();
                    }
                    steps.push_back(Point2::new(c.x - last.x, c.y - last.y));
                    *last = c;
                }
            }
        }
        if self.tracks.len() > frame.tracks.len() {
            self.tracks.retain(|id, _| frame.tracks.iter().any(|t| t.id == *id));
        }
    }

    /// The median step of `track_id` (px per omni frame), once it has at least `min_steps`.
    pub fn velocity(&self, track_id: u64, min_steps: usize) -> Option<Point2> {
        let (_, steps) = self.tracks.get(&track_id)?;
        if steps.len() < min_steps.max(1) {
            return None;
        }
        let median = |f: fn(&Point2) -> f64| {
            let mut v: Vec<f64> = steps.iter().map(f).collect();
            v.sort_unstable_by(f64::total_cmp);
            let n = v.len();
            if n % 2 == 1 {
                v[n / 2]
            } else {
                0.5 * (v[n / 2 - 1] + v[n / 2])
            }
        };
        Some(Point2::new(median(|p| p.x), median(|p| p.y)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Rect;
    use crate::omni::pipeline::OmniTrack;

    fn frame(k: u64, tracks: &[(u64, Point2)]) -> OmniFrame {
        let tracks = tracks.iter().map(|&(id, c)| OmniTrack { centroid: c, ..OmniTrack::at_box(id, Rect::new(c.x - 2.0, c.y - 2.0, 4.0, 4.0), Point2::new(0.0, 0.0)) }).collect();
        OmniFrame { frame: k, tracks, events: Vec::new() }
    }

    #[test]
    fn the_median_step_ignores_a_centroid_jump() {
        let mut m = TrackMotion::new(12);
        let mut x = 100.0;
        for k in 0..20u64 {
            // A walker at 1 px/frame whose blob jumps 8 px ahead at frame 15 (a merge).
            x += if k == 15 { 9.0 } else { 1.0 };
            m.observe(&frame(k, &[(3, Point2::new(x, 50.0 + 0.5 * k as f64))]));
        }
        assert_eq!(m.velocity(3, 6), Some(Point2::new(1.0, 0.5)));
        assert_eq!(m.velocity(4, 1), None, "an unknown track");
    }

    #[test]
    fn a_new_track_has_no_velocity_until_it_has_steps_and_a_lost_one_is_forgotten() {
        let mut m = TrackMotion::new(12);
        m.observe(&frame(0, &[(3, Point2::new(10.0, 10.0))]));
        assert_eq!(m.velocity(3, 1), None, "one position is no step");
        for k in 1..4u64 {
            m.observe(&frame(k, &[(3, Point2::new(10.0 + 2.0 * k as f64, 10.0)), (5, Point2::new(0.0, 0.0))]));
        }
        assert_eq!(m.velocity(3, 6), None, "3 steps are fewer than asked for");
        assert_eq!(m.velocity(3, 3), Some(Point2::new(2.0, 0.0)));
        m.observe(&frame(4, &[(5, Point2::new(0.0, 0.0))]));
        assert_eq!(m.velocity(3, 1), None);
        assert!(m.tracks.len() == 1);
    }
}
