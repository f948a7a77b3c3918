//! Scoring the omni system's output against simulated ground truth: tracking (CLEAR MOT / ID
//! metrics), classification (confusion matrix over objects) and counting.
//!
//! Inputs are plain values, not simulator or pipeline types, so any source of truth can be scored.
//! Per frame: the gt observations (object id, omni bbox, visible fraction) and the system's
//! **confirmed** tracks (id, bbox, current final class or `None`); per object: its true class and
//! whether it crossed the classification region. Definitions:
//! - A gt observation is **don't care** when its visible fraction is below
//!   `min_visible_fraction` or its bbox area below `min_area_px` (nobody can be asked to track an
//!   object that is hidden or a few pixels big).
//! - Tracking: [`MotAccumulator`] on those boxes (IoU ≥ 0.5).
//! - A track's **final class** is the last non-`None` class it reported (the omni loop sets it
//!   when the track leaves the region and does not change it afterwards).
//! - An object's **track** is the track CLEAR-matched to it in the most frames (ties: lower track
//!   id, the one born first); its **predicted class** is that track's final class.
//! - **Confusion** over the objects that crossed the region: true class vs predicted class;
//!   objects never matched, or whose track has no final class, go to the unclassified column.
//! - **Counting**: `truth` = objects that crossed the region. A track is *counted* when it has a
//!   final class and the object it matched in most frames (ties: lower object id) crossed the
//!   region — what a counter reading the system's "classified" events would count, minus tracks on
//!   nothing. `objects_counted` = distinct objects with at least one counted track, so
//!   `counted − objects_counted` tracks counted an object twice (fragmented tracks).

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use super::confusion::{ConfusionMatrix, ConfusionReport};
use super::mot::{MotAccumulator, MotBox, MotSummary};
use super::EvalError;
use crate::class::ObjectClass;
use crate::geom::Rect;

/// Thresholds that make a gt observation don't care.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OmniScoreConfig {
    /// Observations less visible than this (0..1) are don't care.
    pub min_visible_fraction: f64,
    /// Observations whose bbox area (px²) is below this are don't care.
    pub min_area_px: f64,
}

impl Default for OmniScoreConfig {
    fn default() -> Self {
        // 40 px² ≈ a 6x7 box at 528x480: about the smallest blob the omni loop keeps.
        Self { min_visible_fraction: 0.3, min_area_px: 40.0 }
    }
}

impl OmniScoreConfig {
    pub fn validate(&self) -> Result<(), EvalError> {
        if !(0.0..=1.0).contains(&self.min_visible_fraction) {
            return Err(EvalError::Config {
                field: "min_visible_fraction",
                problem: format!("must be in [0, 1], got {}", self.min_visible_fraction),
            });
        }
        if !(self.min_area_px.is_finite() && self.min_area_px >= 0.0) {
            return Err(EvalError::Config {
                field: "min_area_px",
                problem: format!("must be finite and ≥ 0, got {}", self.min_area_px),
            });
        }
        Ok(())
    }
}

/// What the ground truth says about one object over the whole run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GtObjectInfo {
    pub id: u64,
    pub class: ObjectClass,
    /// The object passed through the classification region (it should be classified and counted).
    pub crossed_region: bool,
}

/// One gt object in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GtObservation {
    pub id: u64,
    pub bbox: Rect,
    /// Fraction of the object not occluded and inside the image, 0..1.
    pub visible_fraction: f64,
}

/// One confirmed system track in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SystemTrack {
    pub id: u64,
    pub bbox: Rect,
    /// Final omni class once decided, else `None`.
    pub class: Option<ObjectClass>,
}

/// One frame of gt and system output.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct OmniFrame {
    pub frame: u64,
    pub gt: Vec<GtObservation>,
    pub tracks: Vec<SystemTrack>,
}

/// Counting figures (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct CountingScore {
    /// Objects that crossed the region.
    pub truth: u64,
    /// Classified tracks whose main object crossed the region.
    pub counted: u64,
    /// Distinct crossing objects with at least one counted track.
    pub objects_counted: u64,
    /// Every track with a final class (what a naive counter would report).
    pub classified_tracks: u64,
    /// Classified tracks never matched to any object.
    pub spurious_tracks: u64,
    /// objects_counted / truth − (counted − objects_counted) / truth: each missed object and each
    /// double count costs one; 0 when truth is 0.
    pub accuracy: f64,
}

/// Outcome for one gt object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObjectResult {
    pub id: u64,
    pub class: ObjectClass,
    pub crossed_region: bool,
    /// The track matched to it in most frames.
    pub track: Option<u64>,
    /// Frames matched to that track.
    pub matched_frames: u64,
    pub predicted: Option<ObjectClass>,
}

/// The full score of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OmniScore {
    pub tracking: MotSummary,
    /// Over objects that crossed the region.
    pub confusion: ConfusionMatrix,
    pub classification: ConfusionReport,
    pub counting: CountingScore,
    /// Every object that was observed or listed, by id.
    pub objects: Vec<ObjectResult>,
}

/// Streaming scorer: feed frames in time order with [`OmniScorer::add_frame`], then
/// [`OmniScorer::finish`]. Keeps only per-id counters, so long runs need no frame storage.
#[derive(Debug, Clone)]
pub struct OmniScorer {
    cfg: OmniScoreConfig,
    objects: HashMap<u64, GtObjectInfo>,
    acc: MotAccumulator,
    /// (gt id, track id) → frames CLEAR-matched.
    matched: HashMap<(u64, u64), u64>,
    final_class: HashMap<u64, ObjectClass>,
    gt_boxes: Vec<MotBox>,
    hyp_boxes: Vec<MotBox>,
}

impl OmniScorer {
    pub fn new(cfg: OmniScoreConfig, objects: &[GtObjectInfo]) -> Result<Self, EvalError> {
        cfg.validate()?;
        let mut map = HashMap::with_capacity(objects.len());
        for o in objects {
            if map.insert(o.id, *o).is_some() {
                return Err(EvalError::DuplicateObject { id: o.id });
            }
        }
        Ok(Self {
            cfg,
            objects: map,
            acc: MotAccumulator::new(),
            matched: HashMap::new(),
            final_class: HashMap::new(),
            gt_boxes: Vec::new(),
            hyp_boxes: Vec::new(),
        })
    }

    /// Whether an observation is don't care under this configuration.
    pub fn is_dont_care(&self, o: &GtObservation) -> bool {
        o.visible_fraction < self.cfg.min_visible_fraction || o.bbox.area() < self.cfg.min_area_px
    }

    pub fn add_frame(&mut self, f: &OmniFrame) -> Result<(), EvalError> {
        if let Some(o) = f.gt.iter().find(|o| !self.objects.contains_key(&o.id)) {
            return Err(EvalError::UnknownObject { frame: f.frame, id: o.id });
        }
        let mut gt = std::mem::take(&mut self.gt_boxes);
        let mut hyp = std::mem::take(&mut self.hyp_boxes);
        gt.clear();
        gt.extend(f.gt.iter().map(|o| MotBox { id: o.id, rect: o.bbox, dont_care: self.is_dont_care(o) }));
        hyp.clear();
        hyp.extend(f.tracks.iter().map(|t| MotBox::new(t.id, t.bbox)));
        let res = self.acc.add_numbered_frame(f.frame, &gt, &hyp);
        self.gt_boxes = gt;
        self.hyp_boxes = hyp;
        res?;
        for &(g, h) in self.acc.last_matches() {
            *self.matched.entry((g, h)).or_default() += 1;
        }
        for t in &f.tracks {
            if let Some(c) = t.class {
                self.final_class.insert(t.id, c);
            }
        }
        Ok(())
    }

    pub fn finish(&self) -> OmniScore {
        // Best partner of each gt object and of each track: most frames, ties to the lower id.
        let better = |n: u64, id: u64, cur: Option<(u64, u64)>| match cur {
            None => true,
            Some((best_n, best_id)) => n > best_n || (n == best_n && id < best_id),
        };
        let mut track_of: HashMap<u64, (u64, u64)> = HashMap::new(); // gt → (frames, track)
        let mut object_of: HashMap<u64, (u64, u64)> = HashMap::new(); // track → (frames, gt)
        for (&(g, h), &n) in &self.matched {
            if better(n, h, track_of.get(&g).copied()) {
                track_of.insert(g, (n, h));
            }
            if better(n, g, object_of.get(&h).copied()) {
                object_of.insert(h, (n, g));
            }
        }

        let mut ids: Vec<u64> = self.objects.keys().copied().collect();
        ids.sort_unstable();
        let mut confusion = ConfusionMatrix::new();
        let mut objects = Vec::with_capacity(ids.len());
        for id in ids {
            let info = self.objects[&id];
            let (matched_frames, track) = match track_of.get(&id) {
                Some(&(n, h)) => (n, Some(h)),
                None => (0, None),
            };
            let predicted = track.and_then(|h| self.final_class.get(&h).copied());
            if info.crossed_region {
                confusion.add(info.class, predicted);
            }
            objects.push(ObjectResult {
                id,
                class: info.class,
                crossed_region: info.crossed_region,
                track,
                matched_frames,
                predicted,
            });
        }

        let mut counting = CountingScore {
            truth: self.objects.values().filter(|o| o.crossed_region).count() as u64,
            classified_tracks: self.final_class.len() as u64,
            ..Default::default()
        };
        let mut counted_objects: Vec<u64> = Vec::new();
        for h in self.final_class.keys() {
            match object_of.get(h) {
                None => counting.spurious_tracks += 1,
                Some(&(_, g)) if self.objects.get(&g).is_some_and(|o| o.crossed_region) => {
                    counting.counted += 1;
                    counted_objects.push(g);
                }
                Some(_) => {}
            }
        }
        counted_objects.sort_unstable();
        counted_objects.dedup();
        counting.objects_counted = counted_objects.len() as u64;
        if counting.truth > 0 {
            let doubles = counting.counted - counting.objects_counted;
            counting.accuracy = (counting.objects_counted as f64 - doubles as f64) / counting.truth as f64;
        }

        OmniScore {
            tracking: self.acc.summary(),
            confusion,
            classification: confusion.report(),
            counting,
            objects,
        }
    }
}

/// Scores a whole run at once (see [`OmniScorer`]).
pub fn score_omni(cfg: OmniScoreConfig, objects: &[GtObjectInfo], frames: &[OmniFrame]) -> Result<OmniScore, EvalError> {
    let mut s = OmniScorer::new(cfg, objects)?;
    for f in frames {
        s.add_frame(f)?;
    }
    Ok(s.finish())
}
