//! Scoring the whole hybrid system on a simulated scenario (`hybridcam eval`, PTZ part).
//!
//! The omni loop runs exactly as in [`super::omni_eval`] and is scored the same way; in the same
//! lockstep the PTZ loop ([`PtzPipeline`]) gets each omni frame, steers a [`SimPtzDriver`] on a
//! [`SimClock`] and sees the PTZ frame the simulator renders for the driver's pose during the
//! exposure. Per ground-truth object that crossed the region, its track is the one omni scoring
//! matched to it most often (so omni, PTZ-only and hybrid are scored on the same objects), and:
//! - **PTZ-only** class: the vote of the SVM the H/W decider picked, over that track's PTZ frames;
//! - **hybrid** class: the vote of the SVM the track's final omni class picks;
//! - **wrong_svm**: the route used (decider majority for PTZ-only, omni class for hybrid) differs
//!   from the true class's route. Objects the PTZ never classified are unclassified.
//!
//! **Follow** (only with a target class): every PTZ frame while the job is `Follow` counts; the
//! followed track's object is the one omni scoring matched to it. A frame is *on target* when
//! that object's true PTZ box centre lies in the middle half of the frame (both axes); the *fill*
//! is its box height over the frame height, averaged over the frames where it is visible.

use super::omni_eval::{evaluate_omni_with, OmniEvalParams, OmniEvalReport};
use super::LockstepError;
use crate::class::ObjectClass;
use crate::classify::knn::KnnModel;
use crate::classify::svm::{PtzClassifier, PtzRoute};
use crate::clock::SimClock;
use crate::driver::sim::SimPtzDriver;
use crate::driver::PtzDriver;
use crate::eval::confusion::{ConfusionMatrix, ConfusionReport};
use crate::geom::Rect;
use crate::image::BgrImage;
use crate::mapping::lead::LeadMode;
use crate::mapping::lut::Lut;
use crate::omni::pipeline::OmniConfig;
use crate::ptz::foreground::ForegroundParams;
use crate::ptz::pipeline::{PtzLoopConfig, PtzPipeline, PtzVotes};
use crate::ptz::scheduler::Job;
use crate::sim::scenario::Scenario;
use crate::sim::Simulator;
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// β(0) of the paper's lead: the paper does not give it; 2 leads by up to three frames.
pub const PAPER_BETA_MAX: f64 = 2.0;

/// Settings of a hybrid evaluation run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HybridEvalParams {
    pub omni: OmniEvalParams,
    pub lead: LeadMode,
    /// Follow objects of this class (`None`: classify jobs only).
    pub target_class: Option<ObjectClass>,
    /// Zoom while following.
    pub follow_zoom: bool,
    /// PTZ foreground settings (the defaults suit 1024x768 PTZ frames).
    pub foreground: ForegroundParams,
}

impl Default for HybridEvalParams {
    fn default() -> Self {
        Self { omni: OmniEvalParams::default(), lead: PtzLoopConfig::default().lead, target_class: None, follow_zoom: true, foreground: ForegroundParams::default() }
    }
}

/// The lead laws `--lead` selects.
pub fn lead_by_name(name: &str) -> Result<LeadMode, LockstepError> {
    match name {
        "paper" => Ok(LeadMode::Paper { beta_max: PAPER_BETA_MAX }),
        "delay" => Ok(PtzLoopConfig::default().lead),
        "none" => Ok(LeadMode::None),
        other => Err(LockstepError::Invalid { what: "lead", reason: format!("{other:?}: expected paper, delay or none") }),
    }
}

/// One PTZ answer scored like the omni one, plus the objects sent to the wrong SVM.
#[derive(Debug, Clone, Serialize)]
pub struct RouteScore {
    pub classification: ConfusionReport,
    pub wrong_svm: u64,
}

/// Following figures (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FollowReport {
    /// PTZ frames while following.
    pub frames: u64,
    pub on_target_ratio: f64,
    pub mean_fill: f64,
    /// Following frames where the target's true box was in the PTZ frame.
    pub visible_frames: u64,
    /// Following frames whose track matched no ground-truth object (counted as off target).
    pub unmatched_frames: u64,
    /// Distinct tracks followed.
    pub targets: u64,
}

/// Per object: the three answers.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct HybridObject {
    pub id: u64,
    pub class: ObjectClass,
    pub track: Option<u64>,
    pub omni: Option<ObjectClass>,
    pub ptz_only: Option<ObjectClass>,
    pub hybrid: Option<ObjectClass>,
    pub ptz_frames: u32,
}

/// `hybridcam eval` with the PTZ side.
#[derive(Debug, Clone, Serialize)]
pub struct HybridEvalReport {
    pub omni: OmniEvalReport,
    pub ptz_only: RouteScore,
    pub hybrid: RouteScore,
    pub follow: Option<FollowReport>,
    pub lead: LeadMode,
    /// Mean wall time of the PTZ loop per frame (rendering excluded), ms.
    pub ptz_ms_per_frame: f64,
    /// Crossing objects only.
    pub per_object: Vec<HybridObject>,
}

/// One following frame: the followed track and the true PTZ boxes in view.
struct FollowFrame {
    track: u64,
    boxes: Vec<(u64, Rect)>,
}

/// Runs omni and PTZ loops over `params.omni.seconds` of `scenario` and scores both (module docs).
pub fn evaluate_hybrid(
    scenario: Scenario,
    knn: &KnnModel,
    omni: Option<OmniConfig>,
    lut: &Lut,
    models: &PtzClassifier,
    params: &HybridEvalParams,
    progress: impl FnMut(u64, u64),
) -> Result<HybridEvalReport, LockstepError> {
    let sim = Simulator::new(scenario)?;
    let s = sim.scenario();
    let (pw, ph) = (s.ptz.width as f64, s.ptz.height as f64);
    let mut cfg = PtzLoopConfig {
        lead: params.lead,
        fps: sim.fps(),
        follow_zoom: params.follow_zoom,
        foreground: params.foreground,
        hfov_1x_deg: s.ptz.hfov_deg,
        zoom_max: s.ptz.zoom_max,
        home: sim.ptz_home(),
        ..Default::default()
    };
    cfg.scheduler.target_class = params.target_class;
    cfg.scheduler.follow_enabled = params.target_class.is_some();
    let clock = SimClock::new(sim.time_s());
    let mut driver = SimPtzDriver::builder(clock.clone())
        .dynamics(s.ptz_dynamics())
        .home(sim.ptz_home())
        .build()
        .map_err(|e| LockstepError::Invalid { what: "PTZ dynamics", reason: e.to_string() })?;
    let mech = driver.mechanics_handle();
    let mut ptz = PtzPipeline::new(cfg, lut, models)?;
    let mut frame = BgrImage::new(0, 0);
    let mut follow_frames = Vec::new();
    let mut busy = Duration::ZERO;
    let mut n = 0u64;
    let omni_report = evaluate_omni_with(sim, knn, omni, &params.omni, progress, |sim, omni_out| {
        clock.set(sim.time_s());
        let status = driver.status();
        let (open, close) = {
            let mut m = mech.lock().map_err(|_| LockstepError::Invalid { what: "PTZ mechanics", reason: "lock poisoned".into() })?;
            sim.exposure_poses(&mut m)
        };
        sim.render_ptz(open, close, &mut frame);
        let t0 = Instant::now();
        ptz.process(sim.time_s(), omni_out, &frame, status, &mut driver as &mut dyn PtzDriver)?;
        busy += t0.elapsed();
        n += 1;
        if let Job::Follow { track_id, .. } = ptz.scheduler().job() {
            let boxes = sim.truth().objects.iter().filter_map(|o| o.ptz_bbox.map(|b| (o.id as u64, b))).collect();
            follow_frames.push(FollowFrame { track: track_id, boxes });
        }
        Ok(())
    })?;
    let votes = ptz.votes();
    let (per_object, ptz_only, hybrid) = score_routes(&omni_report, votes);
    let follow = params.target_class.map(|_| score_follow(&omni_report, &follow_frames, pw, ph));
    Ok(HybridEvalReport {
        omni: omni_report,
        ptz_only,
        hybrid,
        follow,
        lead: params.lead,
        ptz_ms_per_frame: busy.as_secs_f64() * 1e3 / n.max(1) as f64,
        per_object,
    })
}

/// PTZ-only and hybrid answers for the crossing objects of the omni report (module docs).
fn score_routes(omni: &OmniEvalReport, votes: &BTreeMap<u64, PtzVotes>) -> (Vec<HybridObject>, RouteScore, RouteScore) {
    let (mut c_ptz, mut c_hyb) = (ConfusionMatrix::new(), ConfusionMatrix::new());
    let (mut wrong_ptz, mut wrong_hyb) = (0, 0);
    let mut objects = Vec::new();
    for o in omni.per_object.iter().filter(|o| o.crossed_region) {
        let v = o.track.and_then(|t| votes.get(&t)).filter(|v| v.frames > 0);
        let ptz_only = v.and_then(|v| v.ptz_only_class());
        let hybrid = v.zip(o.predicted).and_then(|(v, c)| v.hybrid_class(c));
        let true_route = PtzRoute::for_class(o.class);
        if ptz_only.is_some() && v.map(|v| v.ptz_only_route()) != Some(true_route) {
            wrong_ptz += 1;
        }
        if hybrid.is_some() && o.predicted.map(PtzRoute::for_class) != Some(true_route) {
            wrong_hyb += 1;
        }
        c_ptz.add(o.class, ptz_only);
        c_hyb.add(o.class, hybrid);
        objects.push(HybridObject {
            id: o.id,
            class: o.class,
            track: o.track,
            omni: o.predicted,
            ptz_only,
            hybrid,
            ptz_frames: v.map_or(0, |v| v.frames),
        });
    }
    (
        objects,
        RouteScore { classification: c_ptz.report(), wrong_svm: wrong_ptz },
        RouteScore { classification: c_hyb.report(), wrong_svm: wrong_hyb },
    )
}

fn score_follow(omni: &OmniEvalReport, frames: &[FollowFrame], w: f64, h: f64) -> FollowReport {
    // Track → object: the object omni scoring matched to it (lowest id if several).
    let mut object_of: BTreeMap<u64, u64> = BTreeMap::new();
    for o in &omni.per_object {
        if let Some(t) = o.track {
            object_of.entry(t).or_insert(o.id);
        }
    }
    let (mut on, mut visible, mut unmatched, mut fill) = (0u64, 0u64, 0u64, 0.0);
    let mut targets: Vec<u64> = frames.iter().map(|f| f.track).collect();
    targets.dedup();
    targets.sort_unstable();
    targets.dedup();
    for f in frames {
        let Some(&obj) = object_of.get(&f.track) else {
            unmatched += 1;
            continue;
        };
        let Some(&(_, b)) = f.boxes.iter().find(|(id, _)| *id == obj) else { continue };
        visible += 1;
        fill += (b.h / h).min(1.0);
        let c = b.center();
        if (c.x - w / 2.0).abs() <= w / 4.0 && (c.y - h / 2.0).abs() <= h / 4.0 {
            on += 1;
        }
    }
    let n = frames.len() as u64;
    FollowReport {
        frames: n,
        on_target_ratio: if n == 0 { 0.0 } else { on as f64 / n as f64 },
        mean_fill: if visible == 0 { 0.0 } else { fill / visible as f64 },
        visible_frames: visible,
        unmatched_frames: unmatched,
        targets: targets.len() as u64,
    }
}
