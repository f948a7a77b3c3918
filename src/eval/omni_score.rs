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

use std::collections::{BTreeMap, HashMap};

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
    /// Observations with fewer visible pixels than this are don't care: a detector that drops
    /// blobs below `min_area` (DESIGN §2: cats, dogs, noise) cannot be asked to find them.
    pub min_pixels: u32,
}

impl Default for OmniScoreConfig {
    fn default() -> Self {
        // 40 px² ≈ a 6x7 box at 528x480: about the smallest blob the omni loop keeps.
        Self { min_visible_fraction: 0.3, min_area_px: 40.0, min_pixels: 0 }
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
    /// Visible pixels of the object (its silhouette area); `u32::MAX` when unknown.
    pub pixels: u32,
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
    /// Each track's best partner: the object it was matched to in most frames (ties to the
    /// lower id). Not the inverse of `objects[..].track`: two objects can share a best track.
    #[serde(default)]
    pub track_objects: BTreeMap<u64, u64>,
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
        o.visible_fraction < self.cfg.min_visible_fraction || o.bbox.area() < self.cfg.min_area_px || o.pixels < self.cfg.min_pixels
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
            track_objects: object_of.iter().map(|(&h, &(_, g))| (h, g)).collect(),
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

#[cfg(test)]
mod tests {
    use super::*;
    use ObjectClass::*;

    fn rect(k: u64) -> Rect {
        Rect::new(100.0 * k as f64, 0.0, 20.0, 20.0)
    }

    fn obs(id: u64, visible_fraction: f64) -> GtObservation {
        GtObservation { id, bbox: rect(id), visible_fraction, pixels: u32::MAX }
    }

    fn trk(id: u64, on: u64, class: Option<ObjectClass>) -> SystemTrack {
        SystemTrack { id, bbox: rect(on), class }
    }

    /// Objects 1 car, 2 van, 3 pedestrian crossed the region; 4 motorcycle and 5 car did not;
    /// 5 is only 10 % visible (don't care). Six frames:
    /// - object 1 tracked by 10 throughout, classified car from frame 5;
    /// - object 2 tracked by 11 (frames 1-2, classified car) then by 12 (3-6, classified van);
    /// - object 3 never tracked; object 4 tracked by 14, never classified; 15 sits on object 5;
    /// - track 13 is clutter far away, classified pedestrian.
    fn scenario() -> (Vec<GtObjectInfo>, Vec<OmniFrame>) {
        let objects = vec![
            GtObjectInfo { id: 1, class: Car, crossed_region: true },
            GtObjectInfo { id: 2, class: Van, crossed_region: true },
            GtObjectInfo { id: 3, class: Pedestrian, crossed_region: true },
            GtObjectInfo { id: 4, class: Motorcycle, crossed_region: false },
            GtObjectInfo { id: 5, class: Car, crossed_region: false },
        ];
        let frames = (1..=6)
            .map(|f| {
                let mut tracks = vec![trk(10, 1, (f >= 5).then_some(Car))];
                tracks.push(if f <= 2 { trk(11, 2, Some(Car)) } else { trk(12, 2, (f == 6).then_some(Van)) });
                tracks.push(SystemTrack { id: 13, bbox: Rect::new(900.0, 900.0, 20.0, 20.0), class: Some(Pedestrian) });
                tracks.push(trk(14, 4, None));
                tracks.push(trk(15, 5, None));
                OmniFrame { frame: f, gt: vec![obs(1, 1.0), obs(2, 0.8), obs(3, 1.0), obs(4, 0.5), obs(5, 0.1)], tracks }
            })
            .collect();
        (objects, frames)
    }

    #[test]
    fn synthetic_run_by_hand() {
        let (objects, frames) = scenario();
        let s = score_omni(OmniScoreConfig::default(), &objects, &frames).unwrap();
        // Tracking: 24 regular gt boxes (object 5 is don't care), 18 matched, 6 missed
        // (object 3), 6 FPs (track 13; track 15 is ignored), 1 switch (object 2: 11 → 12).
        let t = &s.tracking;
        assert_eq!((t.gt_count, t.matches, t.fn_, t.fp, t.id_switches, t.ignored), (24, 18, 6, 6, 1, 6));
        assert!((t.mota - 11.0 / 24.0).abs() < 1e-12);
        // Classification over objects 1-3: car right, van right (track 12 has 4 frames against
        // 11's 2), pedestrian unclassified.
        assert_eq!(s.confusion.count(Car, Car), 1);
        assert_eq!(s.confusion.count(Van, Van), 1);
        assert_eq!(s.confusion.unclassified, [0, 0, 0, 1]);
        assert!((s.classification.accuracy - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(s.classification.accuracy_classified, 1.0);
        let o2 = s.objects.iter().find(|o| o.id == 2).unwrap();
        assert_eq!((o2.track, o2.matched_frames, o2.predicted), (Some(12), 4, Some(Van)));
        let o4 = s.objects.iter().find(|o| o.id == 4).unwrap();
        assert_eq!((o4.track, o4.predicted), (Some(14), None));
        // Counting: truth 3; tracks 10, 11, 12 count (11 and 12 both on object 2), 13 is spurious.
        let c = s.counting;
        assert_eq!((c.truth, c.counted, c.objects_counted, c.classified_tracks, c.spurious_tracks), (3, 3, 2, 4, 1));
        assert!((c.accuracy - 1.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn a_track_belongs_to_the_object_it_was_on_longest_when_two_objects_share_it() {
        // Track 20 is on walker 1 for two frames, then on walker 2 for four: it is the best
        // track of both, and its own object is walker 2, not the lower id.
        let objects = [1, 2].map(|id| GtObjectInfo { id, class: Pedestrian, crossed_region: true });
        let frames: Vec<OmniFrame> = (1..=6).map(|f| OmniFrame { frame: f, gt: vec![obs(1, 1.0), obs(2, 1.0)], tracks: vec![trk(20, if f <= 2 { 1 } else { 2 }, None)] }).collect();
        let s = score_omni(OmniScoreConfig::default(), &objects, &frames).unwrap();
        assert_eq!(s.objects.iter().map(|o| o.track).collect::<Vec<_>>(), vec![Some(20), Some(20)]);
        assert_eq!(s.track_objects, BTreeMap::from([(20, 2)]));
    }

    #[test]
    fn dont_care_thresholds_are_parameters() {
        let (objects, frames) = scenario();
        // With no visibility threshold object 5 is scored and track 15 tracks it.
        let cfg = OmniScoreConfig { min_visible_fraction: 0.0, min_area_px: 0.0, min_pixels: 0 };
        let s = score_omni(cfg, &objects, &frames).unwrap();
        assert_eq!((s.tracking.gt_count, s.tracking.matches, s.tracking.ignored), (30, 24, 0));
        // Boxes of 400 px² are "tiny" under a 500 px² threshold: everything is don't care.
        let cfg = OmniScoreConfig { min_visible_fraction: 0.0, min_area_px: 500.0, min_pixels: 0 };
        let s = score_omni(cfg, &objects, &frames).unwrap();
        assert_eq!((s.tracking.gt_count, s.tracking.fp), (0, 6));
        let scorer = OmniScorer::new(OmniScoreConfig::default(), &objects).unwrap();
        assert!(scorer.is_dont_care(&obs(1, 0.29)) && !scorer.is_dont_care(&obs(1, 0.3)));
    }

    #[test]
    fn perfect_system_scores_perfectly() {
        let objects: Vec<_> = ObjectClass::ALL
            .iter()
            .enumerate()
            .map(|(i, &class)| GtObjectInfo { id: i as u64 + 1, class, crossed_region: true })
            .collect();
        let frames: Vec<_> = (1..=5)
            .map(|f| OmniFrame {
                frame: f,
                gt: objects.iter().map(|o| obs(o.id, 1.0)).collect(),
                tracks: objects.iter().map(|o| trk(o.id + 100, o.id, (f == 5).then_some(o.class))).collect(),
            })
            .collect();
        let s = score_omni(OmniScoreConfig::default(), &objects, &frames).unwrap();
        assert_eq!((s.tracking.mota, s.tracking.idf1), (1.0, 1.0));
        assert_eq!(s.classification.accuracy, 1.0);
        assert_eq!((s.counting.truth, s.counting.counted, s.counting.accuracy), (4, 4, 1.0));
        let v = serde_json::to_value(&s).unwrap();
        assert_eq!(v["classification"]["confusion"][3], serde_json::json!([0, 0, 0, 1]));
    }

    #[test]
    fn bad_inputs_are_named_errors() {
        let objects = [GtObjectInfo { id: 1, class: Car, crossed_region: true }];
        let mut s = OmniScorer::new(OmniScoreConfig::default(), &objects).unwrap();
        let e = s.add_frame(&OmniFrame { frame: 7, gt: vec![obs(2, 1.0)], tracks: vec![] }).unwrap_err();
        assert_eq!(e.to_string(), "frame 7: ground-truth object 2 is not in the object list");
        let e = s
            .add_frame(&OmniFrame { frame: 8, gt: vec![], tracks: vec![trk(3, 1, None), trk(3, 1, None)] })
            .unwrap_err();
        assert_eq!(e.to_string(), "frame 8: hypothesis id 3 appears more than once");
        let dup = [objects[0], objects[0]];
        assert!(matches!(OmniScorer::new(OmniScoreConfig::default(), &dup), Err(EvalError::DuplicateObject { id: 1 })));
        let bad = OmniScoreConfig { min_visible_fraction: 1.5, ..Default::default() };
        assert!(OmniScorer::new(bad, &objects).unwrap_err().to_string().contains("min_visible_fraction"));
    }
}
