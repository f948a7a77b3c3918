//! Multi-object tracker: one constant-velocity Kalman filter per track, Hungarian assignment on
//! Euclidean centroid distance with a gate, tentative → confirmed → coasting → lost life cycle.
//!
//! Per frame ([`Tracker::update`]):
//! 1. every track predicts one frame ahead (its bbox moves with the prediction);
//! 2. **confirmed** tracks (including coasting ones) are assigned first, against all detections;
//!    then **tentative** tracks against the detections left. This cascade keeps a noise-born
//!    tentative from stealing the detection of an established object;
//! 3. the gate of a track is `min(gate_max_px, gate_px + gate_sigmas · σ)`, σ the RMS position
//!    standard deviation of its prediction: it widens for newborn tracks (unknown velocity) and
//!    while a track coasts, and stays tight for a steadily tracked one;
//! 4. unmatched detections start tentative tracks, *except* those whose centroid lies inside the
//!    predicted bbox of a confirmed track: when a blob splits for a frame (a car's cabin and body
//!    separated by the background model) the fragment is part of an object we already follow, and
//!    a tentative born from it would fight that track for detections in the following frames;
//! 5. a tentative track is confirmed after `confirm_hits` consecutive hits (its birth counts as the
//!    first) and deleted by its first miss; a confirmed track coasts on its prediction for up to
//!    `max_misses` consecutive missed frames and is lost at the next miss.
//!
//! Ids are `u64` from 1 and never reused. Velocities are per frame (see [`super::kalman`]).

use serde::{Deserialize, Serialize};

use super::assign::{Assignment, Hungarian};
use super::kalman::{CvNoise, KalmanCv};
use crate::geom::{Point2, Rect};
use crate::omni::blobs::Blob;

/// Errors of the tracker module (configuration only: updating cannot fail).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrackerError {
    /// A configuration field is out of range.
    #[error("tracker config: {field} {problem}")]
    Config { field: &'static str, problem: String },
}

/// One detected object in a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// Measured centroid (px). Detections with a non-finite centroid are ignored.
    pub centroid: Point2,
    /// Upright bounding rectangle (px).
    pub bbox: Rect,
    /// Silhouette pixel count.
    pub area: u32,
    /// Opaque caller index (e.g. the blob's index in the caller's list); the tracker only copies it.
    pub payload: usize,
}

impl Detection {
    /// A detection from a blob; `payload` is whatever lets the caller find the blob again.
    pub fn from_blob(blob: &Blob, payload: usize) -> Self {
        Self { centroid: blob.centroid, bbox: blob.bbox, area: blob.area, payload }
    }
}

/// Tracker parameters (file/API form; check with [`TrackerConfig::validate`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerConfig {
    /// Base gate on centroid distance, px.
    pub gate_px: f64,
    /// Gate growth per px of predicted position standard deviation (0 = fixed gate).
    pub gate_sigmas: f64,
    /// Upper bound of the grown gate, px (≥ `gate_px`).
    pub gate_max_px: f64,
    /// Consecutive hits (birth included) that confirm a tentative track (≥ 1).
    pub confirm_hits: u32,
    /// Consecutive missed frames a confirmed track survives by coasting.
    pub max_misses: u32,
    /// Do not start tracks from detections inside a confirmed track's predicted bbox.
    pub suppress_births_in_tracks: bool,
    /// Kalman noise.
    pub noise: CvNoise,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            gate_px: 40.0,
            gate_sigmas: 3.0,
            gate_max_px: 80.0,
            confirm_hits: 3,
            max_misses: 5,
            suppress_births_in_tracks: true,
            noise: CvNoise::default(),
        }
    }
}

fn bad(field: &'static str, problem: impl Into<String>) -> TrackerError {
    TrackerError::Config { field, problem: problem.into() }
}

impl TrackerConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), TrackerError> {
        let pos = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(field, format!("must be finite and > 0, got {v}")))
            }
        };
        pos("gate_px", self.gate_px)?;
        pos("noise.measurement_std", self.noise.measurement_std)?;
        pos("noise.initial_velocity_std", self.noise.initial_velocity_std)?;
        for (field, v) in [("gate_sigmas", self.gate_sigmas), ("noise.accel_std", self.noise.accel_std)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(field, format!("must be finite and ≥ 0, got {v}")));
            }
        }
        if !(self.gate_max_px.is_finite() && self.gate_max_px >= self.gate_px) {
            return Err(bad("gate_max_px", format!("must be finite and ≥ gate_px ({}), got {}", self.gate_px, self.gate_max_px)));
        }
        if self.confirm_hits == 0 {
            return Err(bad("confirm_hits", "must be ≥ 1, got 0"));
        }
        Ok(())
    }
}

/// Life-cycle state of a live track.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TrackState {
    /// Born recently, not yet `confirm_hits` hits; deleted by its first miss.
    Tentative,
    /// Confirmed and matched this frame.
    Confirmed,
    /// Confirmed but missed this frame: position and bbox come from the prediction.
    Coasting,
}

/// What the tracker says about one live track after a frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrackReport {
    pub id: u64,
    pub state: TrackState,
    /// Filtered position (px).
    pub position: Point2,
    /// Filtered velocity (px/frame).
    pub velocity: Point2,
    /// Last matched detection's bbox; while coasting, moved along with the prediction.
    pub bbox: Rect,
    /// Index into this frame's detection slice of the detection matched to the track, if any.
    pub detection: Option<usize>,
    /// Frames with a matched detection, birth included.
    pub hits: u32,
    /// Frames since birth, the birth frame counting as 1.
    pub age: u32,
    /// Consecutive missed frames (0 when matched this frame).
    pub misses: u32,
}

/// Result of one [`Tracker::update`].
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct TrackerUpdate {
    /// Frame number, from 1.
    pub frame: u64,
    /// Every live track (tentative ones included), in increasing id order.
    pub tracks: Vec<TrackReport>,
    /// Ids confirmed this frame.
    pub confirmed: Vec<u64>,
    /// Ids of confirmed tracks lost this frame (more than `max_misses` consecutive misses).
    pub lost: Vec<u64>,
    /// Ids of tentative tracks deleted this frame (missed before confirmation).
    pub deleted: Vec<u64>,
}

impl TrackerUpdate {
    fn clear(&mut self) {
        self.tracks.clear();
        self.confirmed.clear();
        self.lost.clear();
        self.deleted.clear();
    }
}

#[derive(Debug, Clone)]
struct Track {
    id: u64,
    kf: KalmanCv,
    bbox: Rect,
    /// This frame's predicted bbox (before any match), for birth suppression.
    predicted_bbox: Rect,
    state: TrackState,
    hits: u32,
    age: u32,
    misses: u32,
    matched: Option<usize>,
}

impl Track {
    fn is_confirmed(&self) -> bool {
        self.state != TrackState::Tentative
    }
}

/// The multi-object tracker (owns its tracks and reusable work buffers).
#[derive(Debug, Clone)]
pub struct Tracker {
    cfg: TrackerConfig,
    tracks: Vec<Track>,
    next_id: u64,
    frame: u64,
    solver: Hungarian,
    asg: Assignment,
    costs: Vec<f64>,
    rows: Vec<usize>,
    cols: Vec<usize>,
    taken: Vec<bool>,
}

impl Tracker {
    /// A tracker with a validated configuration.
    pub fn new(cfg: TrackerConfig) -> Result<Self, TrackerError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            tracks: Vec::new(),
            next_id: 1,
            frame: 0,
            solver: Hungarian::new(),
            asg: Assignment::default(),
            costs: Vec::new(),
            rows: Vec::new(),
            cols: Vec::new(),
            taken: Vec::new(),
        })
    }

    pub fn config(&self) -> &TrackerConfig {
        &self.cfg
    }

    /// Frames processed so far.
    pub fn frame(&self) -> u64 {
        self.frame
    }

    /// Number of live tracks (tentative included).
    pub fn live_tracks(&self) -> usize {
        self.tracks.len()
    }

    /// Processes one frame's detections.
    pub fn update(&mut self, detections: &[Detection]) -> TrackerUpdate {
        let mut out = TrackerUpdate::default();
        self.update_into(detections, &mut out);
        out
    }

    /// [`Tracker::update`] into a caller-owned result, so a steady loop does not allocate.
    pub fn update_into(&mut self, detections: &[Detection], out: &mut TrackerUpdate) {
        out.clear();
        self.frame += 1;
        out.frame = self.frame;

        for t in &mut self.tracks {
            let before = t.kf.position();
            t.kf.predict();
            let after = t.kf.position();
            t.bbox.x += after.x - before.x;
            t.bbox.y += after.y - before.y;
            t.predicted_bbox = t.bbox;
            t.age = t.age.saturating_add(1);
            t.matched = None;
        }

        self.taken.clear();
        self.taken.extend(detections.iter().map(|d| !(d.centroid.x.is_finite() && d.centroid.y.is_finite())));
        self.assign_stage(detections, true);
        self.assign_stage(detections, false);

        // Apply matches and misses; drop tracks whose life ended.
        let (cfg, confirmed, lost, deleted) = (&self.cfg, &mut out.confirmed, &mut out.lost, &mut out.deleted);
        self.tracks.retain_mut(|t| match t.matched {
            Some(j) => {
                let d = &detections[j];
                t.kf.update(d.centroid);
                t.bbox = d.bbox;
                t.hits = t.hits.saturating_add(1);
                t.misses = 0;
                if t.state == TrackState::Tentative && t.hits >= cfg.confirm_hits {
                    confirmed.push(t.id);
                }
                if t.is_confirmed() || t.hits >= cfg.confirm_hits {
                    t.state = TrackState::Confirmed;
                }
                true
            }
            None if t.state == TrackState::Tentative => {
                deleted.push(t.id);
                false
            }
            None => {
                t.misses = t.misses.saturating_add(1);
                if t.misses > cfg.max_misses {
                    lost.push(t.id);
                    false
                } else {
                    t.state = TrackState::Coasting;
                    true
                }
            }
        });

        self.spawn(detections, out);

        out.tracks.extend(self.tracks.iter().map(|t| TrackReport {
            id: t.id,
            state: t.state,
            position: t.kf.position(),
            velocity: t.kf.velocity(),
            bbox: t.bbox,
            detection: t.matched,
            hits: t.hits,
            age: t.age,
            misses: t.misses,
        }));
    }

    /// One Hungarian pass: tracks of one maturity against the detections still free.
    fn assign_stage(&mut self, detections: &[Detection], confirmed_stage: bool) {
        self.rows.clear();
        self.rows.extend(
            self.tracks.iter().enumerate().filter(|(_, t)| t.is_confirmed() == confirmed_stage).map(|(i, _)| i),
        );
        self.cols.clear();
        self.cols.extend((0..detections.len()).filter(|&j| !self.taken[j]));
        if self.rows.is_empty() || self.cols.is_empty() {
            return;
        }
        let (n, m) = (self.rows.len(), self.cols.len());
        self.costs.clear();
        for &i in &self.rows {
            let t = &self.tracks[i];
            let gate = (self.cfg.gate_px + self.cfg.gate_sigmas * t.kf.position_std()).min(self.cfg.gate_max_px);
            let p = t.kf.position();
            self.costs.extend(self.cols.iter().map(|&j| {
                let d = p.dist(detections[j].centroid);
                if d <= gate {
                    d
                } else {
                    f64::INFINITY
                }
            }));
        }
        // Per-pair gating is already in the costs (∞), and their magnitudes are bounded by
        // gate_max_px, so the solver cannot fail here; on the impossible error nobody matches.
        if self.solver.solve(&self.costs, n, m, f64::INFINITY, &mut self.asg).is_err() {
            return;
        }
        for &(r, c) in &self.asg.pairs {
            let j = self.cols[c];
            self.tracks[self.rows[r]].matched = Some(j);
            self.taken[j] = true;
        }
    }

    /// Starts tracks from the detections nobody took.
    fn spawn(&mut self, detections: &[Detection], out: &mut TrackerUpdate) {
        for (j, d) in detections.iter().enumerate() {
            if self.taken[j] {
                continue;
            }
            let inside = |r: &Rect| {
                d.centroid.x >= r.x && d.centroid.x <= r.right() && d.centroid.y >= r.y && d.centroid.y <= r.bottom()
            };
            if self.cfg.suppress_births_in_tracks && self.tracks.iter().any(|t| t.is_confirmed() && inside(&t.predicted_bbox)) {
                continue;
            }
            let id = self.next_id;
            self.next_id += 1;
            let state = if self.cfg.confirm_hits <= 1 {
                out.confirmed.push(id);
                TrackState::Confirmed
            } else {
                TrackState::Tentative
            };
            self.tracks.push(Track {
                id,
                kf: KalmanCv::new(d.centroid, self.cfg.noise),
                bbox: d.bbox,
                predicted_bbox: d.bbox,
                state,
                hits: 1,
                age: 1,
                misses: 0,
                matched: Some(j),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(x: f64, y: f64, payload: usize) -> Detection {
        Detection { centroid: Point2::new(x, y), bbox: Rect::new(x - 5.0, y - 5.0, 10.0, 10.0), area: 100, payload }
    }

    fn tracker() -> Tracker {
        Tracker::new(TrackerConfig::default()).unwrap()
    }

    #[test]
    fn life_cycle_confirm_coast_lose() {
        let mut tr = tracker();
        let mut confirmed_at = None;
        for f in 1..=10u64 {
            let u = tr.update(&[det(100.0 + 3.0 * f as f64, 50.0, 0)]);
            assert_eq!(u.tracks.len(), 1);
            assert_eq!(u.tracks[0].id, 1);
            if !u.confirmed.is_empty() {
                confirmed_at = Some(f);
            }
        }
        assert_eq!(confirmed_at, Some(3));
        // Five missed frames: coasting at the predicted position.
        for k in 1..=5u32 {
            let u = tr.update(&[]);
            assert_eq!(u.tracks[0].state, TrackState::Coasting);
            assert_eq!(u.tracks[0].misses, k);
            assert!(u.lost.is_empty());
            assert!((u.tracks[0].velocity.x - 3.0).abs() < 0.3);
        }
        let u = tr.update(&[]);
        assert_eq!(u.lost, vec![1]);
        assert!(u.tracks.is_empty());
        // A new object later gets a fresh id.
        let u = tr.update(&[det(10.0, 10.0, 0)]);
        assert_eq!(u.tracks[0].id, 2);
    }

    #[test]
    fn coasting_track_is_reacquired_and_bbox_moves_with_prediction() {
        let mut tr = tracker();
        for f in 0..8 {
            tr.update(&[det(100.0 + 4.0 * f as f64, 50.0, 0)]);
        }
        let before = tr.update(&[]).tracks[0];
        let after = tr.update(&[]).tracks[0];
        assert!((after.bbox.x - before.bbox.x - 4.0).abs() < 0.5, "{before:?} {after:?}");
        // Object reappears where the prediction says (frame index 10).
        let u = tr.update(&[det(140.0, 50.0, 7)]);
        assert_eq!(u.tracks.len(), 1);
        assert_eq!(u.tracks[0].state, TrackState::Confirmed);
        assert_eq!(u.tracks[0].detection, Some(0));
    }

    #[test]
    fn tentative_deleted_on_first_miss() {
        let mut tr = tracker();
        tr.update(&[det(10.0, 10.0, 0)]);
        tr.update(&[det(11.0, 10.0, 0)]);
        let u = tr.update(&[]);
        assert_eq!(u.deleted, vec![1]);
        assert!(u.tracks.is_empty() && u.lost.is_empty());
    }

    #[test]
    fn split_blob_does_not_spawn_tracks() {
        let mut tr = tracker();
        let big = |x: f64| Detection {
            centroid: Point2::new(x, 100.0),
            bbox: Rect::new(x - 20.0, 90.0, 40.0, 20.0),
            area: 800,
            payload: 0,
        };
        for f in 0..6 {
            tr.update(&[big(100.0 + 2.0 * f as f64)]);
        }
        // Frame 7: the object (centre 112) comes as two halves.
        let halves = [det(102.0, 100.0, 0), det(121.0, 100.0, 1)];
        let u = tr.update(&halves);
        assert_eq!(u.tracks.len(), 1, "{u:?}");
        assert_eq!(u.tracks[0].id, 1);
        let u = tr.update(&[big(114.0)]);
        assert_eq!(u.tracks.iter().map(|t| t.id).collect::<Vec<_>>(), vec![1]);
    }

    #[test]
    fn confirmed_tracks_win_over_tentatives() {
        let mut tr = tracker();
        for f in 0..5 {
            tr.update(&[det(100.0 + f as f64, 100.0, 0)]);
        }
        // A noise tentative appears at 150, then the real object's next detection lies between.
        tr.update(&[det(105.0, 100.0, 0), det(150.0, 100.0, 1)]);
        let u = tr.update(&[det(130.0, 100.0, 0)]);
        let t1 = u.tracks.iter().find(|t| t.id == 1).unwrap();
        assert_eq!(t1.detection, Some(0));
        assert_eq!(u.deleted, vec![2]);
    }

    #[test]
    fn confirm_hits_one_confirms_at_birth_and_bad_configs_are_rejected() {
        let mut tr = Tracker::new(TrackerConfig { confirm_hits: 1, ..Default::default() }).unwrap();
        let u = tr.update(&[det(1.0, 1.0, 0)]);
        assert_eq!(u.confirmed, vec![1]);
        assert_eq!(u.tracks[0].state, TrackState::Confirmed);
        for cfg in [
            TrackerConfig { gate_px: 0.0, ..Default::default() },
            TrackerConfig { gate_max_px: 10.0, ..Default::default() },
            TrackerConfig { confirm_hits: 0, ..Default::default() },
            TrackerConfig { noise: CvNoise { measurement_std: f64::NAN, ..CvNoise::default() }, ..Default::default() },
        ] {
            assert!(Tracker::new(cfg).is_err(), "{cfg:?}");
        }
        let e = Tracker::new(TrackerConfig { gate_px: -1.0, ..Default::default() }).unwrap_err();
        assert!(e.to_string().contains("gate_px"));
    }

    #[test]
    fn config_parses_with_defaults_and_rejects_unknown_keys() {
        let c: TrackerConfig = toml::from_str("gate_px = 30.0\n[noise]\naccel_std = 1.0\nmeasurement_std = 2.0\ninitial_velocity_std = 5.0\n").unwrap();
        assert_eq!(c.gate_px, 30.0);
        assert_eq!(c.confirm_hits, 3);
        assert!(toml::from_str::<TrackerConfig>("gate = 3.0").is_err());
    }

    #[test]
    fn non_finite_detections_are_ignored() {
        let mut tr = tracker();
        let u = tr.update(&[det(f64::NAN, 1.0, 0), det(5.0, 5.0, 1)]);
        assert_eq!(u.tracks.len(), 1);
        assert_eq!(u.tracks[0].detection, Some(1));
    }
}
