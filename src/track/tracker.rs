//! Multi-object tracker: one constant-velocity Kalman filter per track, Hungarian assignment on
//! Euclidean centroid distance with a gate, tentative → confirmed → coasting → lost life cycle,
//! plus two optional blob repairs for background subtraction (shared blobs, partial blobs; see
//! below; both off by default, the config fields say what they measured).
//!
//! Per frame ([`Tracker::update`]):
//! 1. every track predicts one frame ahead (its bbox moves with the prediction);
//! 2. **confirmed** tracks (including coasting ones) are assigned first, against all detections;
//!    then **tentative** tracks against the detections left. This cascade keeps a noise-born
//!    tentative from stealing the detection of an established object;
//! 3. the gate of a track is `min(gate_max_px, gate_px + gate_sigmas · σ)`, σ the RMS position
//!    standard deviation of its prediction: it widens for newborn tracks (unknown velocity) and
//!    while a track coasts, and stays tight for a steadily tracked one. The base `gate_px`
//!    shrinks for small boxes, to `max(gate_min_px, gate_size_factor · longer side)`: how far a
//!    blob may be from the prediction scales with the object's size in the image;
//! 4. **shared blobs** (`share_blobs`): when the predicted boxes of two or more confirmed tracks
//!    lie mostly inside one detection's box (`share_cover`), the objects touch or cross in the
//!    image and the background model returned one blob for them. Giving it to one track (the
//!    assignment would) makes that track's box and centroid those of the group, and leaves the
//!    other to coast until it dies or, worse, takes the first blob that leaves the group, which is
//!    how identities swap when two pedestrians cross. Instead every track of the group *shares*
//!    the blob: it coasts on its own prediction (velocity and box size kept) and is not counted
//!    as missed, for up to `max_shared_frames` frames; when the blob
//!    splits, each track takes the part its prediction points at. (Moving a sharing track's box
//!    into the blob was tried and measured worse, MOTA −0.01 on both seeds: a slow pedestrian's
//!    box sharing a passing car's blob is pushed along by the car.) Two tracks of a group whose
//!    predicted boxes overlap by IoU ≥ 0.5 at nearly the same velocity follow one object (it was
//!    born twice, from two overlapping blobs): they do not share, the assignment decides;
//! 5. **box model** (`box_model`, [`super::boxmodel`]): a confirmed track keeps a smoothed width
//!    and height of its object; an axis of the measured box much shorter than that (a partial
//!    blob) is replaced by the model's extent placed at the prediction around the detection, and
//!    the measured centroid moves with the box; a much longer one is reported but does not
//!    change the model;
//! 6. unmatched detections start tentative tracks, *except* those whose centroid lies inside the
//!    predicted bbox of a confirmed track (`suppress_births_in_tracks`): a fragment of an object
//!    we already follow would fight that track for detections in the following frames;
//! 7. a tentative track is confirmed after `confirm_hits` consecutive hits (its birth counts as the
//!    first) and deleted by its first miss; a confirmed track coasts on its prediction for up to
//!    `max_misses` consecutive missed frames and is lost at the next miss;
//! 8. a matched confirmed track whose heading turned round, or whose speed jumped fourfold or
//!    fell to a fifth from a vehicle's (`split_on_reversal`), had been handed to another
//!    object, and a watched one ([`Tracker::watch_merges`]) that came out of a merge on an
//!    object of another size (`split_on_merge_exit`) had been handed to the other object of the
//!    merge: either is lost, and its detection starts a new track (step 6), reported as its
//!    successor in [`TrackerUpdate::split`].
//!
//! Ids are `u64` from 1 and never reused. Velocities are per frame (see [`super::kalman`]).

use serde::{Deserialize, Serialize};

use super::assign::{Assignment, Hungarian};
use super::boxmodel::{BoxModel, FitParams};
use super::heading::{HeadingCheck, HeadingWindow};
use super::kalman::{CvNoise, KalmanCv};
use super::merge_exit::{MergeCheck, MergeWatch};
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
    /// When > 0, the base gate of a track is at most this many times its box's longer side (but
    /// at least `gate_min_px`): a far object 10 px long whose blob is gone does not take a
    /// walker's blob 35 px away (0 = `gate_px` for every box). 2.0 with a 15 px floor, measured
    /// (README, "Shipped: a gate for the object's size"): on 28 dense seeds 25 wrong hybrid
    /// answers against 29 and 1609 right system answers against 1601; the pedestrian follow on
    /// 24 seeds 0.957 of frames on target against 0.951; MOTA and IDF1 unchanged.
    pub gate_size_factor: f64,
    /// Floor of the size-scaled base gate, px.
    pub gate_min_px: f64,
    /// Consecutive hits (birth included) that confirm a tentative track (≥ 1).
    pub confirm_hits: u32,
    /// Consecutive missed frames a confirmed track survives by coasting.
    pub max_misses: u32,
    /// Do not start tracks from detections inside a confirmed track's predicted bbox.
    pub suppress_births_in_tracks: bool,
    /// Confirmed tracks whose predictions lie in one blob share it (module doc, step 4). Off by
    /// default: on the simulated site (120 s, seeds 201/202) it cuts ID switches by a fifth and
    /// raises IDF1 by 0.04–0.05, but the pedestrian follow of `hybridcam eval` got worse on two
    /// seeds of three (203, 202: on-target 0.63 → 0.45, 0.69 → 0.32) while much better on 201
    /// (0.53 → 0.83): a track kept alive through a group can come out of it on the wrong object,
    /// where the old track would have died and the follow job ended.
    pub share_blobs: bool,
    /// Share of a track's predicted box area (0, 1] that must lie inside a blob's box for the
    /// track to be one of the objects of that blob.
    pub share_cover: f64,
    /// Consecutive frames a track may share a blob; later frames in a shared blob are misses.
    pub max_shared_frames: u32,
    /// Correct measured boxes that disagree with the track's box model (module doc, step 5).
    /// Off by default: on the simulated site it raises MOTA by ~0.02 (seeds 201/202, 120 s) but
    /// lowers counting accuracy (0.74 → 0.68, 0.77 → 0.74) and the pedestrian follow's on-target
    /// ratio (seeds 201/202/203: 0.53 → 0.46, 0.69 → 0.66, 0.63 → 0.62).
    pub box_model: bool,
    /// A measured extent shorter than this share (0, 1) of the model's is completed to the
    /// model's: 0.7 keeps the IoU of an uncorrected short axis ≥ 0.7.
    pub size_tolerance: f64,
    /// A measured extent under this share (0, `size_tolerance`) of the model's is a piece of a
    /// merge that split up, not a partial blob: it replaces the model instead of being completed.
    pub size_min_share: f64,
    /// Rate (0, 1] of the box model's exponential update from agreeing extents.
    pub size_alpha: f64,
    /// Consecutive disagreeing frames after which the detection replaces the model.
    pub max_size_disagreements: u32,
    /// Split a confirmed track whose heading turns round, or whose speed jumps up or falls from
    /// a vehicle's to a walker's ([`super::heading`]): the track is lost and the detection it
    /// was matched to starts a new track, so what was learnt about the first object (its class
    /// votes, its follow) does not carry over to the second. On
    /// (`HeadingCheck::SPLIT`; `HeadingCheck::OFF` turns it off). Measured in the README ("Not
    /// good yet"): on the simulated site, seeds 201–204, 120 s, omni classification 81.1 →
    /// 86.7 % and objects sent to the wrong PTZ SVM 14 → 2; on held-out seeds 205–208 omni
    /// 80.1 → 84.5 %.
    pub split_on_reversal: HeadingCheck,
    /// Split a watched track ([`Tracker::watch_merges`]) that came out of a merge holding an
    /// object of another size ([`super::merge_exit`]), the same way as `split_on_reversal`. On
    /// (`MergeCheck::SPLIT`; `MergeCheck::OFF` turns it off); the omni pipeline watches the
    /// tracks whose class is decided. Measured in the README: wrong hybrid answers on the three
    /// dense sets 13 → 6 (of 530), system answers right 702 → 703; in sparse traffic the same
    /// five wrong answers, system answers 510 → 511.
    pub split_on_merge_exit: MergeCheck,
    /// Kalman noise.
    pub noise: CvNoise,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            gate_px: 40.0,
            gate_sigmas: 3.0,
            gate_max_px: 80.0,
            gate_size_factor: 2.0,
            gate_min_px: 15.0,
            confirm_hits: 3,
            max_misses: 5,
            suppress_births_in_tracks: true,
            share_blobs: false,
            share_cover: 0.8,
            max_shared_frames: 50,
            box_model: false,
            size_tolerance: 0.7,
            size_min_share: 0.4,
            size_alpha: 0.5,
            max_size_disagreements: 5,
            split_on_reversal: HeadingCheck::SPLIT,
            split_on_merge_exit: MergeCheck::SPLIT,
            noise: CvNoise::default(),
        }
    }
}

fn bad(field: &'static str, problem: impl Into<String>) -> TrackerError {
    TrackerError::Config { field, problem: problem.into() }
}

impl TrackerConfig {
    /// The gate before its growth with the prediction's spread, for a track with this box.
    fn base_gate(&self, bbox: &Rect) -> f64 {
        if self.gate_size_factor > 0.0 {
            let scaled = self.gate_size_factor * bbox.w.max(bbox.h);
            self.gate_px.min(scaled.max(self.gate_min_px))
        } else {
            self.gate_px
        }
    }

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
        for (field, v) in [
            ("gate_sigmas", self.gate_sigmas),
            ("gate_size_factor", self.gate_size_factor),
            ("gate_min_px", self.gate_min_px),
            ("noise.accel_std", self.noise.accel_std),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(field, format!("must be finite and ≥ 0, got {v}")));
            }
        }
        for (field, v) in [("share_cover", self.share_cover), ("size_alpha", self.size_alpha)] {
            if !(v > 0.0 && v <= 1.0) {
                return Err(bad(field, format!("must be in (0, 1], got {v}")));
            }
        }
        if !(self.size_tolerance > 0.0 && self.size_tolerance < 1.0) {
            return Err(bad("size_tolerance", format!("must be in (0, 1), got {}", self.size_tolerance)));
        }
        if !(self.size_min_share > 0.0 && self.size_min_share < self.size_tolerance) {
            return Err(bad(
                "size_min_share",
                format!("must be in (0, size_tolerance = {}), got {}", self.size_tolerance, self.size_min_share),
            ));
        }
        if !(self.gate_max_px.is_finite() && self.gate_max_px >= self.gate_px) {
            return Err(bad("gate_max_px", format!("must be finite and ≥ gate_px ({}), got {}", self.gate_px, self.gate_max_px)));
        }
        if self.confirm_hits == 0 {
            return Err(bad("confirm_hits", "must be ≥ 1, got 0"));
        }
        if let Some((field, problem)) = self.split_on_reversal.problem() {
            return Err(bad("split_on_reversal", format!("{field} {problem}")));
        }
        if let Some((field, problem)) = self.split_on_merge_exit.problem() {
            return Err(bad("split_on_merge_exit", format!("{field} {problem}")));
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
    /// Confirmed but without a detection of its own this frame (missed, or sharing a blob with
    /// other tracks): position and bbox come from the prediction.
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
    /// The object's box: the matched detection's (completed by the box model when partial);
    /// while coasting, moved along with the prediction.
    pub bbox: Rect,
    /// Index into this frame's detection slice of the detection matched to the track, if any
    /// (`None` while sharing a blob, whose shape is not the object's).
    pub detection: Option<usize>,
    /// The detection this track shares with other tracks this frame (module doc, step 4).
    pub shared_detection: Option<usize>,
    /// Frames with a matched detection, birth included.
    pub hits: u32,
    /// Frames since birth, the birth frame counting as 1.
    pub age: u32,
    /// Consecutive missed frames (0 when matched this frame; sharing frames are not misses).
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
    /// Of `lost`, the tracks split because their heading turned round (`split_on_reversal`) or
    /// they came out of a merge on another object (`split_on_merge_exit`).
    pub split: Vec<TrackSplit>,
}

/// A track split at a turn or a merge's exit (see [`TrackerConfig::split_on_reversal`] and
/// [`TrackerConfig::split_on_merge_exit`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct TrackSplit {
    /// The track that turned round or came out of the merge (reported lost this frame).
    pub lost: u64,
    /// The new track started from the detection it was matched to, if one was started (a birth
    /// inside another confirmed track is suppressed).
    pub successor: Option<u64>,
}

impl TrackerUpdate {
    fn clear(&mut self) {
        self.tracks.clear();
        self.confirmed.clear();
        self.lost.clear();
        self.deleted.clear();
        self.split.clear();
    }
}

#[derive(Debug, Clone)]
struct Track {
    id: u64,
    kf: KalmanCv,
    bbox: Rect,
    /// This frame's predicted bbox (before any match), for sharing and births.
    predicted_bbox: Rect,
    model: BoxModel,
    state: TrackState,
    hits: u32,
    age: u32,
    misses: u32,
    /// Consecutive frames spent sharing a blob.
    shared_frames: u32,
    matched: Option<usize>,
    /// The blob shared this frame.
    shared: Option<usize>,
    heading: HeadingWindow,
    /// Armed by [`Tracker::watch_merges`] (`None`: the track is not checked).
    merge: Option<MergeWatch>,
}

impl Track {
    fn is_confirmed(&self) -> bool {
        self.state != TrackState::Tentative
    }
}

/// Share of `a`'s area inside `b` (0 for an empty `a`).
fn covered(a: &Rect, b: &Rect) -> f64 {
    let area = a.area();
    if area > 0.0 {
        a.intersection_area(b) / area
    } else {
        0.0
    }
}

/// Predicted boxes overlapping this much at nearly the same velocity follow one object.
const DUPLICATE_IOU: f64 = 0.5;
/// Velocity difference (px/frame) under which two overlapping tracks count as one object: crossing
/// or overtaking objects differ by more (pedestrians crossing ≥ 2 px/frame).
const DUPLICATE_SPEED: f64 = 1.0;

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
    group: Vec<usize>,
    /// The detections of this frame's splits, in `TrackerUpdate::split` order.
    split_detections: Vec<usize>,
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
            group: Vec::new(),
            split_detections: Vec::new(),
        })
    }

    pub fn config(&self) -> &TrackerConfig {
        &self.cfg
    }

    /// Frames processed so far.
    pub fn frame(&self) -> u64 {
        self.frame
    }

    /// From now on, split `id` when it comes out of a merge on another object
    /// (`split_on_merge_exit`); a no-op when the check is off or the track is gone.
    pub fn watch_merges(&mut self, id: u64) {
        if self.cfg.split_on_merge_exit.is_on() {
            if let Some(t) = self.tracks.iter_mut().find(|t| t.id == id && t.merge.is_none()) {
                let v = t.kf.velocity();
                t.merge = Some(MergeWatch::remembering(t.bbox.area(), v.x.hypot(v.y)));
            }
        }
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
            t.shared = None;
        }

        self.taken.clear();
        self.taken.extend(detections.iter().map(|d| !(d.centroid.x.is_finite() && d.centroid.y.is_finite())));
        self.assign_stage(detections, true);
        if self.cfg.share_blobs {
            self.share_stage(detections);
        }
        self.assign_stage(detections, false);

        // Apply matches and misses; drop tracks whose life ended.
        let fit = FitParams {
            tolerance: self.cfg.size_tolerance,
            min_share: self.cfg.size_min_share,
            alpha: self.cfg.size_alpha,
            max_disagreements: self.cfg.max_size_disagreements,
        };
        let (cfg, confirmed, lost, deleted, split, taken) = (&self.cfg, &mut out.confirmed, &mut out.lost, &mut out.deleted, &mut out.split, &mut self.taken);
        let split_detections = &mut self.split_detections;
        split_detections.clear();
        self.tracks.retain_mut(|t| {
            if t.shared.is_some() {
                // Sharing a blob: stay on the prediction (bbox already moved with it).
                t.shared_frames = t.shared_frames.saturating_add(1);
                t.state = TrackState::Coasting;
                return true;
            }
            match t.matched {
                Some(j) => {
                    let d = &detections[j];
                    let (mbox, mcentroid) = (d.bbox, d.centroid);
                    if cfg.box_model && t.is_confirmed() {
                        let f = t.model.fit(&mbox, &t.predicted_bbox, &fit);
                        let (c0, c1) = (mbox.center(), f.bbox.center());
                        t.kf.update(Point2::new(mcentroid.x + c1.x - c0.x, mcentroid.y + c1.y - c0.y));
                        t.bbox = f.bbox;
                    } else {
                        t.kf.update(mcentroid);
                        t.model.observe(&mbox, cfg.size_alpha);
                        t.bbox = mbox;
                    }
                    t.hits = t.hits.saturating_add(1);
                    let missed = t.misses;
                    t.misses = 0;
                    t.shared_frames = 0;
                    if t.state == TrackState::Tentative && t.hits >= cfg.confirm_hits {
                        confirmed.push(t.id);
                    }
                    if t.is_confirmed() || t.hits >= cfg.confirm_hits {
                        t.state = TrackState::Confirmed;
                    }
                    let v = t.kf.velocity();
                    let turned = t.is_confirmed() && t.heading.observe(&cfg.split_on_reversal, v);
                    let swapped = t.is_confirmed() && t.merge.as_mut().is_some_and(|w| w.observe(&cfg.split_on_merge_exit, mbox.area(), mcentroid, v.x.hypot(v.y), missed));
                    if turned || swapped {
                        // The detection is free again: `spawn` starts the second object's track.
                        lost.push(t.id);
                        // The successor is known once `spawn` has run on the freed detection.
                        split.push(TrackSplit { lost: t.id, successor: None });
                        split_detections.push(j);
                        taken[j] = false;
                        return false;
                    }
                    true
                }
                None if t.state == TrackState::Tentative => {
                    deleted.push(t.id);
                    false
                }
                None => {
                    // `shared_frames` stays: a track that ran out of sharing must not share again
                    // after one miss, only after a detection of its own.
                    t.misses = t.misses.saturating_add(1);
                    if t.misses > cfg.max_misses {
                        lost.push(t.id);
                        false
                    } else {
                        t.state = TrackState::Coasting;
                        true
                    }
                }
            }
        });

        self.spawn(detections, out);
        for (s, &j) in out.split.iter_mut().zip(&self.split_detections) {
            s.successor = self.tracks.iter().find(|t| t.age == 1 && t.matched == Some(j)).map(|t| t.id);
        }

        out.tracks.extend(self.tracks.iter().map(|t| TrackReport {
            id: t.id,
            state: t.state,
            position: t.kf.position(),
            velocity: t.kf.velocity(),
            bbox: t.bbox,
            detection: t.matched,
            shared_detection: t.shared,
            hits: t.hits,
            age: t.age,
            misses: t.misses,
        }));
    }

    /// One Hungarian pass: tracks of one maturity against the detections still free.
    fn assign_stage(&mut self, detections: &[Detection], confirmed_stage: bool) {
        self.rows.clear();
        self.rows.extend(
            self.tracks
                .iter()
                .enumerate()
                .filter(|(_, t)| t.is_confirmed() == confirmed_stage && t.shared.is_none())
                .map(|(i, _)| i),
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
            let gate = (self.cfg.base_gate(&t.bbox) + self.cfg.gate_sigmas * t.kf.position_std()).min(self.cfg.gate_max_px);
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

    /// Turns detections covering the predictions of several confirmed tracks into shared blobs
    /// (module doc, step 4). Runs after the confirmed tracks' assignment, so a track whose own
    /// blob is elsewhere has already taken it and does not join a group it merely drifted into.
    fn share_stage(&mut self, detections: &[Detection]) {
        for (j, d) in detections.iter().enumerate() {
            if !d.centroid.x.is_finite() || !d.centroid.y.is_finite() {
                continue;
            }
            let owner = self.tracks.iter().position(|t| t.matched == Some(j));
            if owner.is_none() && self.taken[j] {
                continue; // a non-finite detection
            }
            self.group.clear();
            for (i, t) in self.tracks.iter().enumerate() {
                let free = t.matched.is_none() || t.matched == Some(j);
                if t.is_confirmed()
                    && free
                    && t.shared.is_none()
                    && t.shared_frames < self.cfg.max_shared_frames
                    && covered(&t.predicted_bbox, &d.bbox) >= self.cfg.share_cover
                {
                    self.group.push(i);
                }
            }
            // One object followed twice is not a group: keep the matched (else the older) one.
            let mut k = 0;
            while k < self.group.len() {
                let a = &self.tracks[self.group[k]];
                let dup = self.group.iter().any(|&b| {
                    let b = &self.tracks[b];
                    let (va, vb) = (a.kf.velocity(), b.kf.velocity());
                    b.id != a.id
                        && (owner.is_some_and(|o| self.tracks[o].id == b.id) || (a.matched.is_none() && b.hits > a.hits))
                        && a.predicted_bbox.iou(&b.predicted_bbox) >= DUPLICATE_IOU
                        && va.dist(vb) <= DUPLICATE_SPEED
                });
                if dup {
                    self.group.swap_remove(k);
                } else {
                    k += 1;
                }
            }
            if self.group.len() < 2 {
                continue;
            }
            for &i in &self.group {
                let t = &mut self.tracks[i];
                t.matched = None;
                t.shared = Some(j);
            }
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
                model: BoxModel::new(&d.bbox),
                state,
                hits: 1,
                age: 1,
                misses: 0,
                shared_frames: 0,
                matched: Some(j),
                shared: None,
                heading: HeadingWindow::default(),
                merge: None,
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
    fn a_small_far_object_does_not_jump_to_a_blob_two_lengths_away() {
        // A 10 px object at 1 px/frame whose blob is gone; another blob 30 px off its path.
        let run = |cfg: TrackerConfig| {
            let mut tr = Tracker::new(cfg).unwrap();
            for f in 0..20 {
                tr.update(&[det(100.0 + f as f64, 50.0, 0)]);
            }
            tr.update(&[det(120.0, 80.0, 1)]).tracks.iter().find(|t| t.id == 1).map(|t| t.detection)
        };
        let scaled = TrackerConfig::default();
        assert_eq!(run(TrackerConfig { gate_size_factor: 0.0, ..scaled }), Some(Some(0)), "the fixed 40 px gate takes it");
        assert_eq!(run(scaled), Some(None), "20 px plus the prediction's spread does not: the track coasts");
        // Its own blob where the prediction says is still taken.
        let mut tr = Tracker::new(scaled).unwrap();
        for f in 0..20 {
            tr.update(&[det(100.0 + f as f64, 50.0, 0)]);
        }
        assert_eq!(tr.update(&[det(121.0, 51.0, 3)]).tracks[0].detection, Some(0));
        // A 30 px object keeps the whole 40 px gate.
        let big = |x: f64, y: f64, payload| Detection { bbox: Rect::new(x - 15.0, y - 15.0, 30.0, 30.0), area: 900, ..det(x, y, payload) };
        let mut tr = Tracker::new(scaled).unwrap();
        for f in 0..20 {
            tr.update(&[big(100.0 + f as f64, 50.0, 0)]);
        }
        assert_eq!(tr.update(&[big(120.0, 80.0, 1)]).tracks[0].detection, Some(0));
        for bad in [TrackerConfig { gate_size_factor: -1.0, ..scaled }, TrackerConfig { gate_min_px: f64::NAN, ..scaled }] {
            assert!(Tracker::new(bad).is_err());
        }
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

    fn sharing() -> TrackerConfig {
        TrackerConfig { share_blobs: true, box_model: true, ..Default::default() }
    }

    fn boxed(c: Point2, w: f64, h: f64) -> Detection {
        Detection { centroid: c, bbox: Rect::new(c.x - w / 2.0, c.y - h / 2.0, w, h), area: (w * h) as u32, payload: 0 }
    }

    /// A 20x10 px car at 4 px/frame for 20 frames; then one blob twice as wide for 5 frames (a
    /// van overtaking it); then only the van, 28x28 px, goes on where the track points. Returns
    /// the frame (from 1) where the car's track was split, if it was.
    fn overtaken(arm: bool) -> Option<u64> {
        let mut tr = Tracker::new(TrackerConfig::default()).unwrap();
        for f in 1..=60u64 {
            let x = 100.0 + 4.0 * f as f64;
            let d = match f {
                ..=20 => boxed(Point2::new(x, 50.0), 20.0, 10.0),
                21..=25 => boxed(Point2::new(x + 10.0, 50.0), 40.0, 30.0),
                _ => boxed(Point2::new(x, 50.0), 28.0, 28.0),
            };
            let u = tr.update(&[d]);
            if f == 10 && arm {
                tr.watch_merges(1);
            }
            if u.split.iter().any(|s| s.lost == 1) {
                return Some(f);
            }
        }
        None
    }

    #[test]
    fn a_watched_track_that_comes_out_of_a_merge_on_a_larger_object_is_split() {
        // The van's 784 px² against the car's 200: split once the 8 frames after the merge are in.
        assert_eq!(overtaken(true), Some(34));
        // Unwatched (its class not decided yet), the track goes on with the van.
        assert_eq!(overtaken(false), None);
    }

    #[test]
    fn a_track_armed_while_it_coasts_is_judged_against_the_object_it_held() {
        // A 20x10 px car's track coasts for three frames (the car hidden) and is armed then;
        // its next blob is a 40x30 px van, which later shows 28x28 px alone.
        let mut tr = Tracker::new(TrackerConfig::default()).unwrap();
        let mut split_at = None;
        for f in 1..=60u64 {
            let x = 100.0 + 4.0 * f as f64;
            let d = match f {
                ..=20 => vec![boxed(Point2::new(x, 50.0), 20.0, 10.0)],
                21..=23 => vec![],
                24..=29 => vec![boxed(Point2::new(x, 50.0), 40.0, 30.0)],
                _ => vec![boxed(Point2::new(x, 50.0), 28.0, 28.0)],
            };
            let u = tr.update(&d);
            if f == 22 {
                tr.watch_merges(1);
            }
            if split_at.is_none() && u.split.iter().any(|s| s.lost == 1) {
                split_at = Some(f);
            }
        }
        // The watch remembers the car's 200 px², not the van's first 1200.
        assert_eq!(split_at, Some(38));
    }

    /// Two 12x24 px pedestrians walking towards each other on one row (A from the left at +3
    /// px/frame, B from the right at −3), seen as one blob (their union) while they overlap. Returns
    /// per frame the ids of the tracks nearest to A and to B and the last update.
    fn crossing(cfg: TrackerConfig) -> (Vec<(u64, u64)>, Vec<TrackerUpdate>) {
        let mut tr = Tracker::new(cfg).unwrap();
        let (mut ids, mut updates) = (Vec::new(), Vec::new());
        for f in 0..40 {
            let a = Point2::new(100.0 + 3.0 * f as f64, 200.0);
            let b = Point2::new(220.0 - 3.0 * f as f64, 202.0);
            let (da, db) = (boxed(a, 12.0, 24.0), boxed(b, 12.0, 24.0));
            let dets = if (a.x - b.x).abs() < 16.0 {
                let r = union(&da.bbox, &db.bbox);
                vec![Detection { centroid: r.center(), bbox: r, area: da.area + db.area, payload: 0 }]
            } else {
                vec![da, db]
            };
            let u = tr.update(&dets);
            let nearest = |p: Point2| {
                u.tracks
                    .iter()
                    .filter(|t| t.state != TrackState::Tentative)
                    .min_by(|s, t| s.position.dist(p).total_cmp(&t.position.dist(p)))
                    .map_or(0, |t| t.id)
            };
            ids.push((nearest(a), nearest(b)));
            updates.push(u);
        }
        (ids, updates)
    }

    fn union(a: &Rect, b: &Rect) -> Rect {
        Rect::from_corners(a.x.min(b.x), a.y.min(b.y), a.right().max(b.right()), a.bottom().max(b.bottom()))
    }

    #[test]
    fn a_track_that_turns_round_is_split_and_its_detection_starts_the_successor() {
        // One detection moving right at 2 px/frame, then left: what a track looks like when the
        // tracker has moved it onto an oncoming object.
        let x = |f: usize| if f < 60 { 100.0 + 2.0 * f as f64 } else { 220.0 - 2.0 * (f - 60) as f64 };
        let run = |cfg: TrackerConfig| {
            let mut tr = Tracker::new(cfg).unwrap();
            (0..120).map(|f| tr.update(&[det(x(f), 200.0, 0)])).collect::<Vec<_>>()
        };
        let updates = run(TrackerConfig::default());
        let splits: Vec<(usize, TrackSplit)> = updates
            .iter()
            .enumerate()
            .flat_map(|(f, u)| u.split.iter().map(move |s| (f, *s)))
            .collect();
        assert_eq!(splits.len(), 1, "{splits:?}");
        let (f, s) = splits[0];
        assert!((62..75).contains(&f), "split at frame {f}");
        assert_eq!(s.lost, 1);
        assert_eq!(s.successor, Some(2));
        assert!(updates[f].lost.contains(&1));
        let after = &updates[f + 5].tracks;
        assert_eq!(after.iter().map(|t| (t.id, t.state)).collect::<Vec<_>>(), vec![(2, TrackState::Confirmed)]);
        // Switched off, the one track bends round and lives on.
        let off = TrackerConfig { split_on_reversal: HeadingCheck::OFF, ..TrackerConfig::default() };
        assert!(run(off).iter().all(|u| u.split.is_empty() && u.lost.is_empty()));
        // A config file that sets one field of the check keeps the others; a bad one is named.
        let cfg: TrackerConfig = toml::from_str("[split_on_reversal]\ncos = -0.5").unwrap();
        assert_eq!(cfg.split_on_reversal, HeadingCheck { cos: -0.5, ..HeadingCheck::SPLIT });
        let bad = TrackerConfig { split_on_reversal: HeadingCheck { cos: 2.0, ..HeadingCheck::ROAD }, ..TrackerConfig::default() };
        let e = Tracker::new(bad).unwrap_err().to_string();
        assert!(e.contains("split_on_reversal") && e.contains("cos"), "{e}");
    }

    #[test]
    fn the_merge_exit_split_is_configured_like_the_reversal_split() {
        let cfg: TrackerConfig = toml::from_str("[split_on_merge_exit]\nsize_ratio = 3.0").unwrap();
        assert_eq!(cfg.split_on_merge_exit, MergeCheck { size_ratio: 3.0, ..MergeCheck::SPLIT });
        let cfg: TrackerConfig = toml::from_str("[split_on_merge_exit]\nonset_area_ratio = 0.0").unwrap();
        assert!(!cfg.split_on_merge_exit.is_on());
        let bad = TrackerConfig { split_on_merge_exit: MergeCheck { size_ratio: 0.9, ..MergeCheck::SPLIT }, ..TrackerConfig::default() };
        let e = Tracker::new(bad).unwrap_err().to_string();
        assert!(e.contains("split_on_merge_exit") && e.contains("size_ratio"), "{e}");
        // Off, a watched track is never split.
        let mut off = Tracker::new(TrackerConfig { split_on_merge_exit: MergeCheck::OFF, ..TrackerConfig::default() }).unwrap();
        off.update(&[boxed(Point2::new(10.0, 10.0), 10.0, 10.0)]);
        off.watch_merges(1);
        assert!(off.tracks.iter().all(|t| t.merge.is_none()));
    }

    #[test]
    fn crossing_objects_in_one_merged_blob_share_it_and_keep_their_ids() {
        let (ids, updates) = crossing(sharing());
        // Merged from frame 18 to 22 (|a − b| < 16 px); both confirmed at frame 3.
        let (ia, ib) = ids[5];
        assert!(ia != ib && ia != 0 && ib != 0, "{ids:?}");
        assert!(ids[5..].iter().all(|&p| p == (ia, ib)), "{ids:?}");
        for u in &updates[18..=22] {
            assert_eq!(u.tracks.len(), 2, "{u:?}");
            for t in &u.tracks {
                assert_eq!((t.state, t.shared_detection, t.detection, t.misses), (TrackState::Coasting, Some(0), None, 0), "{t:?}");
                // The box stays the object's size, inside the blob.
                assert_eq!((t.bbox.w, t.bbox.h), (12.0, 24.0));
            }
        }
        assert!(updates.iter().all(|u| u.lost.is_empty() && u.tracks.len() == 2));
    }

    #[test]
    fn without_sharing_the_merged_blob_costs_an_identity() {
        // The same crossing with the old behaviour: one track takes the merged blob and is dragged
        // to the group's centre, so afterwards the two objects do not keep two distinct ids.
        let (ids, _) = crossing(TrackerConfig { share_blobs: false, ..sharing() });
        let (ia, ib) = ids[5];
        assert!(ids[5..].iter().any(|&p| p != (ia, ib)), "{ids:?}");
    }

    #[test]
    fn a_track_born_twice_on_one_object_does_not_share_with_itself() {
        // Two overlapping blobs of one object start two tracks that move together; then the
        // object comes whole: one track takes it, the other coasts (and dies) instead of both
        // sharing it.
        let mut tr = Tracker::new(sharing()).unwrap();
        for f in 0..4 {
            let x = 100.0 + 2.0 * f as f64;
            tr.update(&[boxed(Point2::new(x - 1.0, 100.0), 10.0, 20.0), boxed(Point2::new(x + 1.0, 100.0), 10.0, 20.0)]);
        }
        let u = tr.update(&[boxed(Point2::new(108.0, 100.0), 12.0, 20.0)]);
        assert_eq!(u.tracks.iter().filter(|t| t.detection == Some(0)).count(), 1, "{u:?}");
        assert!(u.tracks.iter().all(|t| t.shared_detection.is_none()), "{u:?}");
    }

    #[test]
    fn sharing_ends_after_max_shared_frames() {
        let cfg = TrackerConfig { max_shared_frames: 3, ..sharing() };
        let mut tr = Tracker::new(cfg).unwrap();
        for f in 0..5 {
            let x = 2.0 * f as f64;
            tr.update(&[boxed(Point2::new(100.0 + x, 100.0), 10.0, 20.0), boxed(Point2::new(130.0 + x, 100.0), 10.0, 20.0)]);
        }
        // A blob covering both predictions, for good.
        let mut shared = Vec::new();
        for f in 5..12 {
            let x = 2.0 * f as f64;
            let r = Rect::new(90.0 + x, 88.0, 50.0, 24.0);
            let u = tr.update(&[Detection { centroid: r.center(), bbox: r, area: 800, payload: 0 }]);
            shared.push(u.tracks.iter().filter(|t| t.shared_detection.is_some()).count());
        }
        assert_eq!(&shared[..3], &[2, 2, 2]);
        assert!(shared[3..].iter().all(|&n| n == 0), "{shared:?}");
    }

    #[test]
    fn partial_blob_is_completed_to_the_object_size() {
        let mut tr = Tracker::new(TrackerConfig { box_model: true, ..Default::default() }).unwrap();
        for f in 0..6 {
            tr.update(&[boxed(Point2::new(100.0 + 2.0 * f as f64, 100.0), 20.0, 30.0)]);
        }
        // Frame 7: only the lower half is detected (object centre at x 112).
        let u = tr.update(&[Detection { centroid: Point2::new(112.0, 107.5), bbox: Rect::new(102.0, 100.0, 20.0, 15.0), area: 300, payload: 0 }]);
        let t = u.tracks[0];
        assert_eq!(t.detection, Some(0));
        assert_eq!((t.bbox.w, t.bbox.h), (20.0, 30.0));
        assert!((t.bbox.y - 85.0).abs() < 1.0, "{t:?}");
        assert!((t.position.y - 100.0).abs() < 1.0, "{t:?}");
        // Without the box model the box is the blob's and the centroid is dragged down.
        let mut tr = Tracker::new(TrackerConfig { box_model: false, ..Default::default() }).unwrap();
        for f in 0..6 {
            tr.update(&[boxed(Point2::new(100.0 + 2.0 * f as f64, 100.0), 20.0, 30.0)]);
        }
        let u = tr.update(&[Detection { centroid: Point2::new(112.0, 107.5), bbox: Rect::new(102.0, 100.0, 20.0, 15.0), area: 300, payload: 0 }]);
        assert_eq!(u.tracks[0].bbox.h, 15.0);
        assert!(u.tracks[0].position.y > 103.0);
    }

    #[test]
    fn new_fields_are_validated() {
        for cfg in [
            TrackerConfig { share_cover: 0.0, ..Default::default() },
            TrackerConfig { share_cover: 1.5, ..Default::default() },
            TrackerConfig { size_tolerance: 1.0, ..Default::default() },
            TrackerConfig { size_min_share: 0.8, ..Default::default() },
            TrackerConfig { size_alpha: f64::NAN, ..Default::default() },
        ] {
            let e = Tracker::new(cfg).unwrap_err();
            assert!(matches!(e, TrackerError::Config { .. }), "{cfg:?}");
        }
        let e = Tracker::new(TrackerConfig { size_min_share: 0.8, ..Default::default() }).unwrap_err();
        assert!(e.to_string().contains("size_min_share"), "{e}");
    }

    #[test]
    fn non_finite_detections_are_ignored() {
        let mut tr = tracker();
        let u = tr.update(&[det(f64::NAN, 1.0, 0), det(5.0, 5.0, 1)]);
        assert_eq!(u.tracks.len(), 1);
        assert_eq!(u.tracks[0].detection, Some(1));
    }
}
