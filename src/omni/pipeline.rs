//! The whole omni loop per frame (DESIGN §2): ABL → clean-up and blobs → tracker → θ per track →
//! classification region with a per-frame kNN vote → events for the PTZ side and the dashboard.
//!
//! One [`OmniPipeline`] owns every buffer and runs single-threaded; a steady loop allocates
//! nothing but the per-frame event/track lists it returns (reused too). Only confirmed tracks
//! (confirmed or coasting) take part in the region logic, so a noise-born tentative track never
//! starts a PTZ job.

use std::time::Instant;

use serde::Serialize;
use thiserror::Error;

use super::abl::{Abl, AblError, AblParams};
use super::blobs::{Blob, BlobError, BlobExtractor, CleanupParams};
use super::region::{RegionConfig, RegionTransition, TrackVote};
use crate::class::ObjectClass;
use crate::classify::features::shape_features;
use crate::classify::knn::{KnnIndex, KnnModel};
use crate::classify::ClassifyError;
use crate::geom::{azimuth_deg, Point2, Rect};
use crate::image::{BgrImage, GrayImage};
use crate::track::tracker::{Detection, TrackState, Tracker, TrackerConfig, TrackerError, TrackerUpdate};

/// Errors of the omni loop; frame errors name the 0-based frame index and the sizes.
#[derive(Debug, Error)]
pub enum OmniError {
    /// A frame of another size than the first one.
    #[error("frame {frame}: size {got_w}x{got_h}, but the loop runs on {expected_w}x{expected_h}")]
    FrameSize { frame: u64, expected_w: usize, expected_h: usize, got_w: usize, got_h: usize },
    /// A frame whose buffer does not hold width × height × channels bytes (wrong pixel type).
    #[error("frame {frame}: {width}x{height} {kind} frame must hold {expected} bytes, holds {got}")]
    FrameBuffer { frame: u64, kind: &'static str, width: usize, height: usize, expected: usize, got: usize },
    /// A frame with no pixels.
    #[error("frame {frame}: empty ({width}x{height})")]
    EmptyFrame { frame: u64, width: usize, height: usize },
    #[error("omni config: {0}")]
    Abl(#[from] AblError),
    #[error("omni config: {0}")]
    Cleanup(#[from] BlobError),
    #[error("omni config: {0}")]
    Tracker(#[from] TrackerError),
    #[error("omni kNN model: {0}")]
    Model(#[from] ClassifyError),
    /// A configuration value out of range.
    #[error("omni config: {field} = {value}: {why}")]
    Config { field: &'static str, value: f64, why: &'static str },
}

/// Everything the omni loop needs besides the kNN model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OmniConfig {
    pub abl: AblParams,
    pub cleanup: CleanupParams,
    pub tracker: TrackerConfig,
    /// The classification region is |θ| ≤ this (degrees).
    pub region_half_deg: f64,
    /// Fisheye centre in the image (px).
    pub center: Point2,
    /// Image direction perpendicular to the road (image angle in degrees, 0 = +x, 90 = +y):
    /// θ = 0 there. A calibration value.
    pub road_normal_deg: f64,
}

impl OmniConfig {
    /// Site defaults for a `width` x `height` omni image with the fisheye centre in the middle and
    /// the road normal pointing down the image.
    pub fn for_size(width: usize, height: usize) -> Self {
        Self {
            abl: AblParams::site(),
            cleanup: CleanupParams::default(),
            tracker: TrackerConfig::default(),
            region_half_deg: 30.0,
            center: Point2::new(width as f64 / 2.0, height as f64 / 2.0),
            road_normal_deg: 90.0,
        }
    }

    fn validate(&self) -> Result<(), OmniError> {
        if !(self.region_half_deg.is_finite() && self.region_half_deg > 0.0 && self.region_half_deg <= 180.0) {
            return Err(OmniError::Config {
                field: "region_half_deg",
                value: self.region_half_deg,
                why: "must be in (0, 180]",
            });
        }
        for (field, v) in [("center.x", self.center.x), ("center.y", self.center.y), ("road_normal_deg", self.road_normal_deg)] {
            if !v.is_finite() {
                return Err(OmniError::Config { field, value: v, why: "must be finite" });
            }
        }
        Ok(())
    }
}

/// One live track after a frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OmniTrack {
    pub id: u64,
    pub state: TrackState,
    /// Upright box of the matched blob (predicted while coasting), px.
    pub bbox: Rect,
    /// Filtered centroid (px).
    pub centroid: Point2,
    /// Filtered velocity (px/frame).
    pub velocity: Point2,
    /// Azimuth around the fisheye centre from the road normal, degrees in (−180, 180].
    pub theta_deg: f64,
    pub in_region: bool,
    /// This frame's kNN class (only inside the region, for a matched blob).
    pub frame_class: Option<ObjectClass>,
    /// The omni class once decided on leaving the region (`None` = UNKNOWN or not yet).
    pub class: Option<ObjectClass>,
    /// Region votes so far, indexed by [`ObjectClass::index`].
    pub votes: [u32; 4],
    /// Omni frames until the track, inside the region and undecided, should leave it (where its
    /// class is decided) at its current velocity ([`RegionConfig::frames_to_exit`]); `None`
    /// otherwise, or when it is not moving outwards.
    pub exit_frames: Option<f64>,
    /// Index of the matched blob in [`OmniPipeline::blobs`] this frame.
    pub blob: Option<usize>,
}

impl OmniTrack {
    /// A confirmed, unclassified track in the region at `bbox` (centroid at its centre) moving
    /// `velocity` px/frame: what planning code needs from a track, for tests and tools that
    /// start from a box rather than from the omni loop.
    pub fn at_box(id: u64, bbox: crate::geom::Rect, velocity: crate::geom::Point2) -> Self {
        Self {
            id,
            state: TrackState::Confirmed,
            bbox,
            centroid: bbox.center(),
            velocity,
            theta_deg: 0.0,
            in_region: true,
            frame_class: None,
            class: None,
            votes: [0; 4],
            exit_frames: None,
            blob: None,
        }
    }
}

/// What the PTZ side and the dashboard are told.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum OmniEvent {
    /// A confirmed track entered the classification region (start a PTZ classify job).
    EnteredRegion { track_id: u64, frame: u64, theta_deg: f64, bbox: Rect, centroid: Point2, velocity: Point2 },
    /// The track left the region (or was lost inside it): its omni class (`None` = UNKNOWN).
    Classified { track_id: u64, frame: u64, class: Option<ObjectClass>, votes: [u32; 4] },
    /// A confirmed track ended; `class` is its decided omni class if it had one.
    Lost { track_id: u64, frame: u64, class: Option<ObjectClass> },
    /// The tracker split `track_id` because its heading turned round or, after its class was
    /// decided, it came out of a merge on an object of another size (it had switched to another
    /// object; `TrackerConfig::split_on_reversal`, `split_on_merge_exit`); `successor` is the
    /// new track on the object it ended on. Comes before the split track's `Lost`.
    Split { track_id: u64, frame: u64, successor: Option<u64> },
}

/// The result of one frame.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct OmniFrame {
    /// 0-based index of the frame in the input.
    pub frame: u64,
    /// Live tracks (tentative included), increasing id.
    pub tracks: Vec<OmniTrack>,
    pub events: Vec<OmniEvent>,
}

/// Nanoseconds spent per stage, summed over the frames processed (for `bench omni`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct StageTimes {
    pub frames: u64,
    /// BGR → grey (only for [`OmniPipeline::process_bgr`]).
    pub gray_ns: u64,
    pub abl_ns: u64,
    /// Opening and closing.
    pub cleanup_ns: u64,
    /// Connected components, area filter, hull and rotated rectangle.
    pub blobs_ns: u64,
    pub tracker_ns: u64,
    /// Shape features + kNN inside the region, votes and events.
    pub classify_ns: u64,
}

impl StageTimes {
    /// Sum of all stages.
    pub fn total_ns(&self) -> u64 {
        self.gray_ns + self.abl_ns + self.cleanup_ns + self.blobs_ns + self.tracker_ns + self.classify_ns
    }
}

/// A frame as the background model takes it.
#[derive(Clone, Copy)]
enum Frame<'a> {
    Gray(&'a GrayImage),
    Bgr(&'a BgrImage),
}

/// Region state of one confirmed track.
#[derive(Debug, Clone)]
struct VoteSlot {
    id: u64,
    vote: TrackVote,
    seen: bool,
}

/// The omni loop (single-threaded, owns its buffers). `'m` is the kNN model's lifetime.
pub struct OmniPipeline<'m> {
    cfg: OmniConfig,
    region: RegionConfig,
    model: &'m KnnModel,
    index: KnnIndex<'m>,
    abl: Abl,
    blobs: BlobExtractor,
    tracker: Tracker,
    gray: GrayImage,
    raw: GrayImage,
    detections: Vec<Detection>,
    update: TrackerUpdate,
    votes: Vec<VoteSlot>,
    out: OmniFrame,
    size: Option<(usize, usize)>,
    frames: u64,
    times: StageTimes,
}

impl<'m> OmniPipeline<'m> {
    /// Validates the configuration and builds the kNN search index once.
    pub fn new(cfg: OmniConfig, model: &'m KnnModel) -> Result<Self, OmniError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            region: RegionConfig { half_angle_deg: cfg.region_half_deg, ..RegionConfig::default() },
            model,
            index: model.index()?,
            abl: Abl::new(cfg.abl)?,
            blobs: BlobExtractor::new(cfg.cleanup)?,
            tracker: Tracker::new(cfg.tracker)?,
            gray: GrayImage::new(0, 0),
            raw: GrayImage::new(0, 0),
            detections: Vec::new(),
            update: TrackerUpdate::default(),
            votes: Vec::new(),
            out: OmniFrame::default(),
            size: None,
            frames: 0,
            times: StageTimes::default(),
        })
    }

    pub fn config(&self) -> &OmniConfig {
        &self.cfg
    }

    /// Frames processed so far (= the index of the next frame).
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Processes one colour frame: compared in colour when the ABL is set to (`abl.colour`, site
    /// mode), else in grey (conversion as OpenCV's `COLOR_BGR2GRAY`).
    pub fn process_bgr(&mut self, frame: &BgrImage) -> Result<&OmniFrame, OmniError> {
        self.check(frame.width, frame.height, frame.data.len(), 3, "BGR")?;
        if self.cfg.abl.colour {
            self.run(Frame::Bgr(frame))?;
            return Ok(&self.out);
        }
        let t = Instant::now();
        let mut gray = std::mem::replace(&mut self.gray, GrayImage::new(0, 0));
        frame.to_gray_into(&mut gray);
        self.times.gray_ns += t.elapsed().as_nanos() as u64;
        let r = self.run(Frame::Gray(&gray));
        self.gray = gray;
        r?;
        Ok(&self.out)
    }

    /// Processes one grey frame.
    pub fn process_gray(&mut self, frame: &GrayImage) -> Result<&OmniFrame, OmniError> {
        self.check(frame.width, frame.height, frame.data.len(), 1, "grey")?;
        self.run(Frame::Gray(frame))?;
        Ok(&self.out)
    }

    /// Ends the run: tracks still inside the region are decided (their `Classified` events).
    pub fn finish(&mut self) -> Vec<OmniEvent> {
        let frame = self.frames.saturating_sub(1);
        let mut events = Vec::new();
        for slot in &mut self.votes {
            if let Some((class, votes)) = slot.vote.finish().and_then(decision) {
                events.push(OmniEvent::Classified { track_id: slot.id, frame, class, votes });
            }
        }
        events
    }

    /// The ABL mask of the last frame, before clean-up.
    pub fn raw_mask(&self) -> &GrayImage {
        &self.raw
    }

    /// The last frame's mask after opening, closing and the area filter (unpacked to bytes on
    /// the first call per frame, hence `&mut`).
    pub fn cleaned_mask(&mut self) -> &GrayImage {
        self.blobs.cleaned_mask()
    }

    /// The last frame's blobs ([`OmniTrack::blob`] indexes these).
    pub fn blobs(&self) -> &[Blob] {
        self.blobs.blobs()
    }

    /// The last frame's result.
    pub fn last(&self) -> &OmniFrame {
        &self.out
    }

    /// Time per stage so far.
    pub fn stage_times(&self) -> &StageTimes {
        &self.times
    }

    fn check(&mut self, w: usize, h: usize, len: usize, channels: usize, kind: &'static str) -> Result<(), OmniError> {
        let frame = self.frames;
        if w == 0 || h == 0 {
            return Err(OmniError::EmptyFrame { frame, width: w, height: h });
        }
        if len != w * h * channels {
            return Err(OmniError::FrameBuffer { frame, kind, width: w, height: h, expected: w * h * channels, got: len });
        }
        match self.size {
            Some((ew, eh)) if (ew, eh) != (w, h) => {
                Err(OmniError::FrameSize { frame, expected_w: ew, expected_h: eh, got_w: w, got_h: h })
            }
            _ => {
                self.size = Some((w, h));
                Ok(())
            }
        }
    }

    fn run(&mut self, frame: Frame<'_>) -> Result<(), OmniError> {
        let t0 = Instant::now();
        match frame {
            Frame::Gray(f) => self.abl.apply(f, &mut self.raw)?,
            Frame::Bgr(f) => self.abl.apply_bgr(f, &mut self.raw)?,
        }
        let t1 = Instant::now();
        self.blobs.clean(&self.raw)?;
        let t2 = Instant::now();
        let blobs = self.blobs.label();
        self.detections.clear();
        self.detections.extend(blobs.iter().enumerate().map(|(i, b)| Detection::from_blob(b, i)));
        let t3 = Instant::now();
        self.tracker.update_into(&self.detections, &mut self.update);
        let t4 = Instant::now();
        self.region_step();
        let t5 = Instant::now();
        let ns = |a: Instant, b: Instant| (b - a).as_nanos() as u64;
        self.times.abl_ns += ns(t0, t1);
        self.times.cleanup_ns += ns(t1, t2);
        self.times.blobs_ns += ns(t2, t3);
        self.times.tracker_ns += ns(t3, t4);
        self.times.classify_ns += ns(t4, t5);
        self.times.frames += 1;
        self.frames += 1;
        Ok(())
    }

    /// θ, kNN vote inside the region and events, for every track of this frame.
    fn region_step(&mut self) {
        let frame = self.frames;
        self.out.frame = frame;
        self.out.tracks.clear();
        self.out.events.clear();
        let blobs = self.blobs.blobs();
        for s in &mut self.votes {
            s.seen = false;
        }
        for r in &self.update.tracks {
            let theta = azimuth_deg(r.position, self.cfg.center, self.cfg.road_normal_deg);
            let mut in_region = self.region.contains(theta, false);
            let blob = r.detection.and_then(|d| self.detections.get(d)).map(|d| d.payload);
            let mut track = OmniTrack {
                id: r.id,
                state: r.state,
                bbox: r.bbox,
                centroid: r.position,
                velocity: r.velocity,
                theta_deg: theta,
                in_region,
                frame_class: None,
                class: None,
                votes: [0; 4],
                exit_frames: None,
                blob,
            };
            if r.state != TrackState::Tentative {
                if in_region {
                    if let Some(b) = blob.and_then(|i| blobs.get(i)) {
                        let f = shape_features(b, self.cfg.center, self.model.hw_mode());
                        track.frame_class = Some(self.index.predict(f.to_array()).0);
                    }
                }
                let pos = match self.votes.iter().position(|s| s.id == r.id) {
                    Some(p) => p,
                    None => {
                        self.votes.push(VoteSlot { id: r.id, vote: TrackVote::new(), seen: false });
                        self.votes.len() - 1
                    }
                };
                let slot = &mut self.votes[pos];
                slot.seen = true;
                let transition = slot.vote.update(&self.region, theta, track.frame_class);
                in_region = slot.vote.inside();
                track.in_region = in_region;
                match transition {
                    Some(RegionTransition::EnteredRegion) => self.out.events.push(OmniEvent::EnteredRegion {
                        track_id: r.id,
                        frame,
                        theta_deg: theta,
                        bbox: r.bbox,
                        centroid: r.position,
                        velocity: r.velocity,
                    }),
                    Some(t) => {
                        if let Some((class, votes)) = decision(t) {
                            self.out.events.push(OmniEvent::Classified { track_id: r.id, frame, class, votes });
                            // Decided means it has left the region: from the next frame on, a
                            // merge it comes out of on another object ends it
                            // (`TrackerConfig::split_on_merge_exit`).
                            self.tracker.watch_merges(r.id);
                        }
                    }
                    None => {}
                }
                track.class = slot.vote.decided().flatten();
                track.votes = slot.vote.votes();
                if in_region && slot.vote.decided().is_none() {
                    let next = Point2::new(r.position.x + r.velocity.x, r.position.y + r.velocity.y);
                    track.exit_frames = self.region.frames_to_exit(theta, azimuth_deg(next, self.cfg.center, self.cfg.road_normal_deg));
                }
            }
            self.out.tracks.push(track);
        }
        for s in &self.update.split {
            self.out.events.push(OmniEvent::Split { track_id: s.lost, frame, successor: s.successor });
        }
        // Confirmed tracks the tracker dropped this frame: decide if inside, then report the loss.
        for &id in &self.update.lost {
            if let Some(pos) = self.votes.iter().position(|s| s.id == id) {
                let mut slot = self.votes.swap_remove(pos);
                if let Some((class, votes)) = slot.vote.finish().and_then(decision) {
                    self.out.events.push(OmniEvent::Classified { track_id: id, frame, class, votes });
                }
                let class = slot.vote.decided().flatten();
                self.out.events.push(OmniEvent::Lost { track_id: id, frame, class });
            }
        }
        // Defensive: a slot whose track vanished without a `lost` report is dropped silently.
        self.votes.retain(|s| s.seen);
    }
}

/// The omni class and votes a region transition decided, if it decided one.
fn decision(t: RegionTransition) -> Option<(Option<ObjectClass>, [u32; 4])> {
    match t {
        RegionTransition::EnteredRegion => None,
        RegionTransition::Classified { class, votes, .. } => Some((Some(class), votes)),
        RegionTransition::Unclassified { .. } => Some((None, [0; 4])),
    }
}
