//! Scoring the whole hybrid system on a simulated scenario (`hybridcam eval`, PTZ part).
//!
//! The omni loop runs exactly as in [`super::omni_eval`] and is scored the same way; in the same
//! lockstep the PTZ loop ([`PtzPipeline`]) gets each omni frame, steers a [`SimPtzDriver`] on a
//! [`SimClock`] and sees the PTZ frame the simulator renders for the driver's pose during the
//! exposure. Per ground-truth object that crossed the region, its track is the one omni scoring
//! matched to it most often (so omni, PTZ-only and hybrid are scored on the same objects), and:
//! - **PTZ-only** class: the vote of the SVM the H/W decider picked, over that track's PTZ frames;
//! - **hybrid** class: the vote of the SVM the track's final omni verdict picks (its class and
//!   the kNN votes behind it, [`HybridRouting`] as the loop was configured);
//! - **wrong_svm**: the route used (decider majority for PTZ-only, the hybrid route for hybrid)
//!   differs from the true class's route. Objects the PTZ never classified are unclassified.
//!
//! **Follow** (only with a target class): every PTZ frame while the job is `Follow` counts; the
//! followed track's object is the one omni scoring matched it to in most frames (two objects can
//! have the same best track: the walker it was on for most of its life is its object, not the
//! one with the lower id) or, for a track omni scoring matched to no object, the object its omni
//! box overlapped in most of its following frames; tracks on no object count as misses. A follow
//! handed over to a new track after its track was lost is scored against the object of the track it began on, so
//! a handover to the wrong object counts as off target. A frame is *on target* when
//! that object's true PTZ box centre lies in the middle half of the frame (both axes); the *fill*
//! is its box height over the frame height, averaged over the frames where it is visible.
//! Beside that figure, for diagnosis only: the frames of each job before its target was first on
//! target (acquisition), and the frames where the track was on another object (an omni identity
//! switch: the camera follows the track, the score its object).

use super::omni_eval::{evaluate_omni_with, OmniEvalParams, OmniEvalReport};
use super::LockstepError;
use crate::class::ObjectClass;
use crate::classify::knn::KnnModel;
use crate::classify::svm::{PtzClassifier, PtzRoute};
use crate::clock::SimClock;
use crate::driver::sim::SimPtzDriver;
use crate::driver::{PtzDriver, PtzPose};
use crate::eval::confusion::{ConfusionMatrix, ConfusionReport};
use crate::geom::{Point2, Rect};
use crate::image::BgrImage;
use crate::mapping::lead::LeadMode;
use crate::mapping::lut::Lut;
use crate::omni::pipeline::OmniConfig;
use crate::ptz::foreground::ForegroundParams;
use crate::mapping::lut::Lookup;
use crate::ptz::hybrid_route::{HybridRouting, OmniVerdict};
use crate::ptz::pipeline::{pixel_of_direction, PtzLoopConfig, PtzPipeline, PtzVotes};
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
    /// The PTZ loop's other settings (scheduler, votes, aims); the fields above, the site's
    /// camera geometry and the frame rate override theirs.
    pub ptz: PtzLoopConfig,
}

impl Default for HybridEvalParams {
    fn default() -> Self {
        Self { omni: OmniEvalParams::default(), lead: PtzLoopConfig::default().lead, target_class: None, follow_zoom: true, foreground: ForegroundParams::default(), ptz: PtzLoopConfig::default() }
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
    /// Distinct follows (by the track each began on).
    pub targets: u64,
    /// Times a follow went on with a new track on its object after its track was lost
    /// (`follow_handover_s`).
    pub handovers: u64,
    /// Diagnosis, not the figure above: frames of each follow job before its target was first on
    /// target (the slew from wherever the camera was), and the on-target ratio without them.
    pub acquisition_frames: u64,
    pub on_target_ratio_after_acquisition: f64,
    /// Frames whose followed track was on another object than its target (an omni identity
    /// switch: the PTZ follows the track, the score its object), and the on-target ratio when
    /// each frame's target is the object the track is on in that frame.
    pub identity_switch_frames: u64,
    pub on_target_ratio_current_object: f64,
    /// How well the camera centres the object its track is on: the lead's own measure, since the
    /// middle half is wide enough to hide a lead's lag. The mean distance of that object's box
    /// centre from the frame centre, in half frames (1: the middle of an edge), over the frames
    /// where the box lies wholly inside the frame (a box cut by an edge has no true centre), and
    /// how many frames those are.
    pub centre_offset_current_object: f64,
    pub centred_frames: u64,
}

/// Why an object got (or did not get) PTZ votes: what the scheduler did with its track and what
/// the PTZ saw during its classify job, checked against the simulator's truth (scoring only).
#[derive(Debug, Clone, Default, Serialize)]
pub struct PtzDiagnosis {
    /// Schedule events of the track, in order (`started: region entered`, `skipped: …`).
    pub schedule: Vec<String>,
    /// PTZ frames while the track's classify job held the camera, and how many were still.
    pub job_frames: u32,
    pub still_frames: u32,
    /// Still frames of the job where the object's true PTZ box was in view (any part / whole).
    pub in_view_frames: u32,
    pub fully_in_view_frames: u32,
    /// Classified frames whose blob best matched (IoU) this object / another object / nothing.
    pub blob_on_object: u32,
    pub blob_on_other: u32,
    pub blob_on_nothing: u32,
    /// Mean IoU of the blob with this object's true PTZ box, and mean H/W of blob and of true box
    /// over the classified frames on this object.
    pub mean_iou: f64,
    pub mean_blob_hw: f64,
    pub mean_true_hw: f64,
    /// Still frames with the object in view where the track's position mapped into the PTZ frame
    /// (LUT + pinhole) was available, lay inside the object's true box grown by half its size,
    /// and the mean offset from the true box centre in box sizes (x, y).
    pub predicted_frames: u32,
    pub predicted_inside: u32,
    pub mean_offset: (f64, f64),
    /// True pixel of the object's centre (projected, may lie outside the frame) on the job's
    /// first and last still frame: tells an aim too far ahead from one behind.
    pub first_still_px: Option<(f64, f64)>,
    pub last_still_px: Option<(f64, f64)>,
    /// Every vote of the track, in its own job or in passing: blob on this object / another
    /// object (best IoU ≥ 0.3) / neither.
    pub votes_on_object: u32,
    pub votes_on_other: u32,
    pub votes_on_nothing: u32,
    /// Of the votes on another object, those whose blob was on the object the omni track itself
    /// overlapped most at that moment: the track had switched objects (a tracker error), not
    /// the PTZ taken the wrong blob.
    pub votes_on_track_switch: u32,
    /// Votes not counted (`vote_speed_ratio`): on this object / on another / on neither.
    pub dropped_on_object: u32,
    pub dropped_on_other: u32,
    pub dropped_on_nothing: u32,
    /// Per vote cast after the omni class was decided: the track's speed ratio then and where
    /// the blob was (1 this object, -1 another, 0 neither).
    pub speed_ratios: Vec<(f64, i8)>,
    /// Every counted vote, for looking at what the SVMs saw.
    pub vote_log: Vec<LoggedVote>,
    /// Zoom of the job's first still frame, and the tallest and widest the object's true box
    /// (clipped to the frame) was over the still frames: a box as tall as the frame is cut off.
    pub still_zoom: Option<f64>,
    pub max_box_px: (f64, f64),
}

/// One counted vote of [`PtzDiagnosis::vote_log`].
#[derive(Debug, Clone, Copy, Serialize)]
pub struct LoggedVote {
    /// Where the blob was, as in [`PtzDiagnosis::speed_ratios`].
    pub place: i8,
    /// Decision values of the pedestrian/motorcycle and the car/van SVM (> 0: pedestrian, van).
    pub decisions: [f64; 2],
    pub bbox: Rect,
    /// The PTZ's true pose then: pan, tilt (degrees), zoom.
    pub pose: [f64; 3],
    /// The voting track's omni blob that frame.
    pub omni_blob: OmniBlob,
    /// The blob's foreground fill ([`CastVote::fill`](crate::ptz::pipeline::CastVote::fill)).
    pub fill: f64,
    /// IoU of the blob with its best-matching true box (0 when none reaches 0.3).
    pub iou: f64,
    /// Other objects with at least 30 % of their true box inside the blob: a merge.
    pub others: u32,
}

/// Whose omni blob a voting track had in the frame of a vote: a vote cast while its track
/// coasts or shares a blob is the likeliest to be on another object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OmniBlob {
    /// A blob of its own.
    Own,
    /// A blob another track also had.
    Shared,
    /// No blob: the track coasted, or was gone.
    None,
}

/// Per object: the three answers.
#[derive(Debug, Clone, Serialize)]
pub struct HybridObject {
    pub id: u64,
    pub class: ObjectClass,
    pub track: Option<u64>,
    pub omni: Option<ObjectClass>,
    /// The kNN votes the omni class was decided on.
    pub omni_votes: Option<[u32; 4]>,
    pub ptz_only: Option<ObjectClass>,
    pub hybrid: Option<ObjectClass>,
    pub ptz_frames: u32,
    /// The PTZ votes of the object's track (decider routes, both SVMs' answers).
    pub votes: Option<PtzVotes>,
    pub diagnosis: PtzDiagnosis,
}

/// `hybridcam eval` with the PTZ side.
#[derive(Debug, Clone, Serialize)]
pub struct HybridEvalReport {
    pub omni: OmniEvalReport,
    pub ptz_only: RouteScore,
    pub hybrid: RouteScore,
    /// The paper's hybrid rule ([`HybridRouting::PLAIN`]: the decided omni class picks the SVM,
    /// whose votes alone decide) on the same objects and votes, for comparison.
    pub hybrid_paper: RouteScore,
    /// The class the system reports per object: the hybrid answer where the PTZ voted, else the
    /// omni one (objects the PTZ never saw keep their first classification).
    pub system: ConfusionReport,
    pub follow: Option<FollowReport>,
    /// Every following frame (`eval --follow-trace`); not in the JSON.
    #[serde(skip)]
    pub follow_trace: Vec<FollowTraceRow>,
    pub lead: LeadMode,
    /// Mean wall time of the PTZ loop per frame (rendering excluded), ms.
    pub ptz_ms_per_frame: f64,
    /// Crossing objects only.
    pub per_object: Vec<HybridObject>,
    /// Schedule events of tracks that are no crossing object's track (spurious tracks,
    /// fragments, objects outside the region): PTZ time spent on nothing that is scored.
    pub other_tracks: BTreeMap<u64, Vec<String>>,
}

/// A followed track overlapping a ground-truth object's omni box by at least this IoU is on it.
pub const FOLLOW_MATCH_IOU: f64 = 0.3;

/// One following frame: the followed track and the true PTZ boxes in view, plus what the camera
/// did (for [`FollowTraceRow`]).
struct FollowFrame {
    t_s: f64,
    since_s: f64,
    track: u64,
    /// The track the follow began on (differs from `track` after a handover): its object is the
    /// follow's target.
    origin: u64,
    boxes: Vec<(u64, Rect)>,
    /// The GT object whose omni box overlaps the followed track's box most this frame.
    omni_match: Option<u64>,
    track_centroid: Point2,
    track_velocity: Point2,
    pose: Option<PtzPose>,
    moving: bool,
    target: Option<PtzPose>,
}

/// One following frame as written by `hybridcam eval --follow-trace` (diagnosis of misses).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FollowTraceRow {
    pub t_s: f64,
    /// Seconds since this follow job started.
    pub job_s: f64,
    pub track: u64,
    /// The track the follow began on (the follow's target is its object).
    pub origin_track: u64,
    /// The scored target object (`None`: unmatched track, a miss).
    pub object: Option<u64>,
    /// Its true PTZ box (`None`: not in the PTZ frame).
    pub ptz_box: Option<Rect>,
    pub on_target: bool,
    /// The object the followed track's omni box overlaps most this frame (differs from `object`
    /// after an omni identity switch).
    pub omni_object: Option<u64>,
    pub track_centroid: Point2,
    pub track_velocity: Point2,
    pub pose: Option<PtzPose>,
    pub moving: bool,
    /// The pose last commanded.
    pub target: Option<PtzPose>,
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
    evaluate_hybrid_with(scenario, knn, omni, lut, models, params, progress, |_, _, _, _| Ok(()))
}

/// [`evaluate_hybrid`], calling `each_frame(sim, ptz_frame, ptz_output, foreground_blobs)` after
/// the PTZ loop processed each frame, so the blobs the loop found and classified can be looked at
/// against the truth (the loop's own training crops, [`super::ptz_dataset::write_loop_dataset`]).
#[allow(clippy::too_many_arguments)]
pub fn evaluate_hybrid_with(
    scenario: Scenario,
    knn: &KnnModel,
    omni: Option<OmniConfig>,
    lut: &Lut,
    models: &PtzClassifier,
    params: &HybridEvalParams,
    progress: impl FnMut(u64, u64),
    mut each_frame: impl FnMut(&Simulator, &BgrImage, &crate::ptz::pipeline::PtzOutput, &[crate::ptz::foreground::PtzBlob]) -> Result<(), LockstepError>,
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
        mount_height_m: Some(sim.ptz_rig().position.z),
        omni_circle: Some((sim.omni_camera().center, sim.omni_camera().circle_radius_px())),
        // Every track's votes are scored at the end.
        vote_retention: None,
        ..params.ptz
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
    let mut diag = Diagnoser::default();
    let hfov = s.ptz.hfov_deg;
    let mut busy = Duration::ZERO;
    let mut n = 0u64;
    let omni_report = evaluate_omni_with(sim, knn, omni, &params.omni, progress, |sim, omni_out| {
        clock.set(sim.time_s());
        let status = driver.status();
        let (pose, moving) = status.as_ref().map_or((None, true), |s| (Some(s.pose), s.moving));
        let (open, close) = {
            let mut m = mech.lock().map_err(|_| LockstepError::Invalid { what: "PTZ mechanics", reason: "lock poisoned".into() })?;
            sim.exposure_poses(&mut m)
        };
        sim.render_ptz(open, close, &mut frame);
        let t0 = Instant::now();
        let out = ptz.process(sim.time_s(), omni_out, &frame, status, &mut driver as &mut dyn PtzDriver)?.clone();
        busy += t0.elapsed();
        n += 1;
        let predicted = |id: u64| {
            let t = omni_out.tracks.iter().find(|t| t.id == id)?;
            let Lookup::Reachable { pan_deg, tilt_deg, .. } = lut.lookup(t.centroid) else { return None };
            pixel_of_direction(pose?, pan_deg, tilt_deg, pw, ph, hfov)
        };
        let omni_object = |id: u64| {
            let Some(t) = omni_out.tracks.iter().find(|t| t.id == id) else { return (None, OmniBlob::None) };
            let truth = sim.truth();
            let best = truth.objects.iter().filter_map(|o| o.omni_bbox.map(|b| (o.id as u64, b.iou(&t.bbox)))).filter(|x| x.1 > 0.0).max_by(|a, b| a.1.total_cmp(&b.1));
            let blob = match t.blob {
                None => OmniBlob::None,
                Some(b) if omni_out.tracks.iter().any(|o| o.id != id && o.blob == Some(b)) => OmniBlob::Shared,
                Some(_) => OmniBlob::Own,
            };
            (best.map(|b| b.0), blob)
        };
        diag.frame(&out, ptz.scheduler().job(), moving, sim, pw, ph, &predicted, &omni_object);
        each_frame(sim, &frame, &out, ptz.blobs())?;
        if let Job::Follow { track_id, since_s, origin_track_id } = ptz.scheduler().job() {
            let truth = sim.truth();
            let boxes = truth.objects.iter().filter_map(|o| o.ptz_bbox.map(|b| (o.id as u64, b))).collect();
            let track = omni_out.tracks.iter().find(|t| t.id == track_id);
            let omni_match = track.and_then(|t| {
                let best = truth.objects.iter().filter_map(|o| o.omni_bbox.map(|b| (o.id as u64, b.iou(&t.bbox)))).max_by(|a, b| a.1.total_cmp(&b.1));
                best.filter(|(_, iou)| *iou >= FOLLOW_MATCH_IOU).map(|(id, _)| id)
            });
            follow_frames.push(FollowFrame {
                t_s: sim.time_s(),
                since_s,
                track: track_id,
                origin: origin_track_id,
                boxes,
                omni_match,
                track_centroid: track.map_or_else(|| Point2::new(f64::NAN, f64::NAN), |t| t.centroid),
                track_velocity: track.map_or_else(|| Point2::new(f64::NAN, f64::NAN), |t| t.velocity),
                pose,
                moving,
                target: ptz.state().target,
            });
        }
        Ok(())
    })?;
    // The answers as published (a tally frozen at its hybrid answer), not the frames after.
    let votes: BTreeMap<u64, PtzVotes> = ptz.votes().keys().filter_map(|&t| ptz.answer_votes(t).map(|v| (t, *v))).collect();
    let (per_object, ptz_only, hybrid, system) = score_routes(&omni_report, &votes, &diag, &cfg.hybrid_routing);
    let (_, _, hybrid_paper, _) = score_routes(&omni_report, &votes, &diag, &HybridRouting::PLAIN);
    let scored: std::collections::BTreeSet<u64> = per_object.iter().filter_map(|o| o.track).collect();
    let other_tracks = diag.schedule.iter().filter(|(t, _)| !scored.contains(t)).map(|(t, e)| (*t, e.clone())).collect();
    let (follow, follow_trace) = match params.target_class {
        Some(_) => {
            let (r, t) = score_follow(&omni_report.track_objects, &follow_frames, pw, ph);
            (Some(r), t)
        }
        None => (None, Vec::new()),
    };
    Ok(HybridEvalReport {
        omni: omni_report,
        ptz_only,
        hybrid,
        hybrid_paper,
        system,
        follow,
        follow_trace,
        lead: params.lead,
        ptz_ms_per_frame: busy.as_secs_f64() * 1e3 / n.max(1) as f64,
        other_tracks,
        per_object,
    })
}

/// PTZ-only and hybrid answers for the crossing objects of the omni report (module docs).
fn score_routes(omni: &OmniEvalReport, votes: &BTreeMap<u64, PtzVotes>, diag: &Diagnoser, routing: &HybridRouting) -> (Vec<HybridObject>, RouteScore, RouteScore, ConfusionReport) {
    let (mut c_ptz, mut c_hyb, mut c_sys) = (ConfusionMatrix::new(), ConfusionMatrix::new(), ConfusionMatrix::new());
    let (mut wrong_ptz, mut wrong_hyb) = (0, 0);
    let mut objects = Vec::new();
    for o in omni.per_object.iter().filter(|o| o.crossed_region) {
        let v = o.track.and_then(|t| votes.get(&t)).filter(|v| v.frames > 0);
        let ptz_only = v.and_then(|v| v.ptz_only_class());
        // The omni verdict as the live loop saw it (a track decided without votes has none).
        let verdict = o.predicted.map(|class| OmniVerdict { class, votes: o.omni_votes.unwrap_or_default() });
        let hybrid = v.zip(verdict.as_ref()).and_then(|(v, c)| v.hybrid_class(c, routing));
        let true_route = PtzRoute::for_class(o.class);
        if ptz_only.is_some() && v.map(|v| v.ptz_only_route()) != Some(true_route) {
            wrong_ptz += 1;
        }
        if hybrid.is_some() && v.zip(verdict.as_ref()).map(|(v, c)| v.hybrid_route(c, routing)) != Some(true_route) {
            wrong_hyb += 1;
        }
        c_ptz.add(o.class, ptz_only);
        c_hyb.add(o.class, hybrid);
        c_sys.add(o.class, hybrid.or(o.predicted));
        objects.push(HybridObject {
            id: o.id,
            class: o.class,
            track: o.track,
            omni: o.predicted,
            omni_votes: o.omni_votes,
            ptz_only,
            hybrid,
            ptz_frames: v.map_or(0, |v| v.frames),
            votes: v.copied(),
            diagnosis: o.track.map(|t| diag.diagnose(t, o.id)).unwrap_or_default(),
        });
    }
    (
        objects,
        RouteScore { classification: c_ptz.report(), wrong_svm: wrong_ptz },
        RouteScore { classification: c_hyb.report(), wrong_svm: wrong_hyb },
        c_sys.report(),
    )
}

/// One still frame as the diagnosis keeps it: the track's predicted PTZ pixel and the objects in
/// view (id, wholly inside the frame, true box).
type StillView = (Option<crate::geom::Point2>, Vec<(u64, bool, Rect)>);
/// One classified blob: its H/W and its best true match (id, IoU, H/W).
type BlobMatch = (f64, Option<(u64, f64, f64)>);
/// One still frame: every object's true centre projected into the PTZ frame (id, pixel).
type Centres = Vec<(u64, (f64, f64))>;
/// One vote as cast, with what the truth says about it.
struct VoteMatch {
    vote: crate::ptz::pipeline::CastVote,
    /// The best-matching object (IoU ≥ 0.3) of the voting blob.
    blob_object: Option<u64>,
    /// The object the track's omni box overlapped most then.
    track_object: Option<u64>,
    /// The PTZ's true pose then (pan, tilt, zoom).
    pose: [f64; 3],
    /// [`LoggedVote::omni_blob`].
    omni_blob: OmniBlob,
    /// [`LoggedVote::iou`].
    iou: f64,
    /// [`LoggedVote::others`].
    others: u32,
}

/// What the PTZ saw per classify job, kept until the track → object match is known.
#[derive(Default)]
struct Diagnoser {
    schedule: BTreeMap<u64, Vec<String>>,
    /// Per track: (job frames, still frames).
    frames: BTreeMap<u64, (u32, u32)>,
    /// Per track, per still frame.
    views: BTreeMap<u64, Vec<StillView>>,
    /// Per track, per still frame.
    centres: BTreeMap<u64, Vec<Centres>>,
    /// Per track, per vote.
    votes: BTreeMap<u64, Vec<VoteMatch>>,
    /// Per track: the zoom of the job's first still frame.
    zooms: BTreeMap<u64, f64>,
    /// Per track, per classified frame.
    blobs: BTreeMap<u64, Vec<BlobMatch>>,
}

impl Diagnoser {
    /// The diagnosis of `track` as seen for ground-truth object `object`.
    fn diagnose(&self, track: u64, object: u64) -> PtzDiagnosis {
        let (job_frames, still_frames) = self.frames.get(&track).copied().unwrap_or_default();
        let mut d = PtzDiagnosis { schedule: self.schedule.get(&track).cloned().unwrap_or_default(), job_frames, still_frames, ..Default::default() };
        for (p, v) in self.views.get(&track).into_iter().flatten() {
            if let Some(&(_, full, b)) = v.iter().find(|(id, _, _)| *id == object) {
                d.in_view_frames += 1;
                d.fully_in_view_frames += full as u32;
                d.max_box_px = (d.max_box_px.0.max(b.w), d.max_box_px.1.max(b.h));
                if let Some(p) = p {
                    let c = b.center();
                    let (ox, oy) = ((p.x - c.x) / b.w.max(1.0), (p.y - c.y) / b.h.max(1.0));
                    d.predicted_frames += 1;
                    d.predicted_inside += (ox.abs() <= 1.0 && oy.abs() <= 1.0) as u32;
                    d.mean_offset.0 += ox;
                    d.mean_offset.1 += oy;
                }
            }
        }
        let px_of = |v: &Centres| v.iter().find(|(id, _)| *id == object).map(|c| c.1);
        let cs = self.centres.get(&track);
        d.first_still_px = cs.and_then(|c| c.first()).and_then(px_of);
        d.last_still_px = cs.and_then(|c| c.last()).and_then(px_of);
        d.still_zoom = self.zooms.get(&track).copied();
        for VoteMatch { vote, blob_object, track_object, pose, omni_blob, iou, others } in self.votes.get(&track).into_iter().flatten() {
            let place = match blob_object {
                Some(id) if *id == object => 1,
                Some(_) => -1,
                None => 0,
            };
            if let Some(r) = vote.speed_ratio {
                d.speed_ratios.push((r, place));
            }
            if let Some(decisions) = vote.decisions {
                d.vote_log.push(LoggedVote { place, decisions, bbox: vote.bbox, pose: *pose, omni_blob: *omni_blob, fill: vote.fill, iou: *iou, others: *others });
            }
            if !vote.counted {
                match place {
                    1 => d.dropped_on_object += 1,
                    -1 => d.dropped_on_other += 1,
                    _ => d.dropped_on_nothing += 1,
                }
                continue;
            }
            match place {
                1 => d.votes_on_object += 1,
                -1 => {
                    d.votes_on_other += 1;
                    d.votes_on_track_switch += (blob_object == track_object) as u32;
                }
                _ => d.votes_on_nothing += 1,
            }
        }
        let k = d.predicted_frames.max(1) as f64;
        d.mean_offset = (d.mean_offset.0 / k, d.mean_offset.1 / k);
        for &(hw, m) in self.blobs.get(&track).into_iter().flatten() {
            match m {
                Some((id, iou, true_hw)) if id == object => {
                    d.blob_on_object += 1;
                    d.mean_iou += iou;
                    d.mean_blob_hw += hw;
                    d.mean_true_hw += true_hw;
                }
                Some(_) => d.blob_on_other += 1,
                None => d.blob_on_nothing += 1,
            }
        }
        let k = d.blob_on_object.max(1) as f64;
        d.mean_iou /= k;
        d.mean_blob_hw /= k;
        d.mean_true_hw /= k;
        d
    }

    /// One PTZ frame (the simulator's truth is read for the diagnosis only).
    #[allow(clippy::too_many_arguments)]
    fn frame(&mut self, out: &crate::ptz::pipeline::PtzOutput, job: Job, moving: bool, sim: &Simulator, w: f64, h: f64, predicted: &dyn Fn(u64) -> Option<crate::geom::Point2>, omni_object: &dyn Fn(u64) -> (Option<u64>, OmniBlob)) {
        use crate::ptz::pipeline::PtzEvent;
        use crate::ptz::scheduler::ScheduleEvent;
        for e in &out.events {
            let (id, text) = match e {
                PtzEvent::Schedule(ScheduleEvent::Started { track_id, t_s, reason, .. }) => (*track_id, format!("{t_s:.2} started: {reason}")),
                PtzEvent::Schedule(ScheduleEvent::Finished { track_id, t_s, reason, .. }) => (*track_id, format!("{t_s:.2} finished: {reason}")),
                PtzEvent::Schedule(ScheduleEvent::Skipped { track_id, t_s, reason, .. }) => (*track_id, format!("{t_s:.2} skipped: {reason}")),
                _ => continue,
            };
            self.schedule.entry(id).or_default().push(text);
        }
        if !out.votes_cast.is_empty() {
            let truth = sim.truth();
            let pose = truth.ptz_pose.map_or([f64::NAN; 3], |p| [p.pan_deg, p.tilt_deg, p.zoom]);
            for v in &out.votes_cast {
                let best = truth.objects.iter().filter_map(|o| o.ptz_bbox.map(|b| (o.id as u64, b.iou(&v.bbox)))).filter(|x| x.1 >= 0.3).max_by(|a, b| a.1.total_cmp(&b.1));
                let (track_object, omni_blob) = omni_object(v.track_id);
                let blob_object = best.map(|b| b.0);
                let others = truth
                    .objects
                    .iter()
                    .filter(|o| Some(o.id as u64) != blob_object)
                    .filter_map(|o| o.ptz_bbox)
                    .filter(|b| b.intersection_area(&v.bbox) >= 0.3 * b.area())
                    .count() as u32;
                self.votes.entry(v.track_id).or_default().push(VoteMatch { vote: *v, blob_object, track_object, pose, omni_blob, iou: best.map_or(0.0, |b| b.1), others });
            }
        }
        let Job::Classify { track_id, .. } = job else { return };
        let f = self.frames.entry(track_id).or_default();
        f.0 += 1;
        if moving {
            return;
        }
        f.1 += 1;
        let truth = sim.truth();
        let boxes: Vec<(u64, Rect)> = truth.objects.iter().filter_map(|o| o.ptz_bbox.map(|b| (o.id as u64, b))).collect();
        let inside = |b: &Rect| b.x > 1.0 && b.y > 1.0 && b.right() < w - 1.0 && b.bottom() < h - 1.0;
        self.views.entry(track_id).or_default().push((predicted(track_id), boxes.iter().map(|(id, b)| (*id, inside(b), *b)).collect()));
        if let Some(pose) = truth.ptz_pose {
            self.zooms.entry(track_id).or_insert(pose.zoom);
            let cam = sim.ptz_rig().camera(pose);
            let c = truth.objects.iter().filter_map(|o| {
                let p = nalgebra::Vector3::new(o.world[0], o.world[1], o.size_m[2] / 2.0);
                cam.project(&p).map(|px| (o.id as u64, (px.x.round(), px.y.round())))
            });
            self.centres.entry(track_id).or_default().push(c.collect());
        }
        if let Some((bbox, ans)) = out.classified {
            let best = boxes.iter().map(|(id, t)| (*id, t.iou(&bbox), t.h / t.w.max(1e-9))).filter(|x| x.1 > 0.0).max_by(|a, b| a.1.total_cmp(&b.1));
            self.blobs.entry(track_id).or_default().push((ans.hw, best));
        }
    }
}

/// The object each followed track followed: the one omni scoring matched the track to in most
/// frames or, for a track omni scoring matched to no object, the object its omni box overlapped
/// in most of its following frames. Tracks on no object stay unmatched (misses).
fn follow_targets(track_objects: &BTreeMap<u64, u64>, frames: &[FollowFrame]) -> BTreeMap<u64, u64> {
    let mut object_of = track_objects.clone();
    let mut overlap: BTreeMap<u64, BTreeMap<u64, u64>> = BTreeMap::new();
    for f in frames.iter().filter(|f| !object_of.contains_key(&f.track)) {
        if let Some(o) = f.omni_match {
            *overlap.entry(f.track).or_default().entry(o).or_default() += 1;
        }
    }
    for (track, counts) in overlap {
        if let Some((&obj, _)) = counts.iter().max_by_key(|(id, n)| (**n, std::cmp::Reverse(**id))) {
            object_of.insert(track, obj);
        }
    }
    object_of
}

/// Middle half of a `w` x `h` frame, both axes.
fn in_middle_half(b: &Rect, w: f64, h: f64) -> bool {
    let c = b.center();
    (c.x - w / 2.0).abs() <= w / 4.0 && (c.y - h / 2.0).abs() <= h / 4.0
}

fn score_follow(track_objects: &BTreeMap<u64, u64>, frames: &[FollowFrame], w: f64, h: f64) -> (FollowReport, Vec<FollowTraceRow>) {
    let object_of = follow_targets(track_objects, frames);
    let (mut on, mut visible, mut unmatched, mut fill) = (0u64, 0u64, 0u64, 0.0);
    let (mut acquiring, mut acquisition, mut switched, mut on_current) = (true, 0u64, 0u64, 0u64);
    let (mut offset, mut centred) = (0.0, 0u64);
    let mut job = None;
    let mut handovers = 0u64;
    let mut targets: Vec<u64> = frames.iter().map(|f| f.origin).collect();
    targets.sort_unstable();
    targets.dedup();
    let mut trace = Vec::with_capacity(frames.len());
    for f in frames {
        let object = object_of.get(&f.origin).copied();
        let ptz_box = object.and_then(|obj| f.boxes.iter().find(|(id, _)| *id == obj).map(|&(_, b)| b));
        let on_target = ptz_box.is_some_and(|b| in_middle_half(&b, w, h));
        match job {
            Some((origin, since, track)) if (origin, since) == (f.origin, f.since_s) => handovers += (track != f.track) as u64,
            _ => acquiring = true,
        }
        job = Some((f.origin, f.since_s, f.track));
        acquiring &= !on_target;
        acquisition += acquiring as u64;
        let current = f.omni_match.or(object);
        switched += (f.omni_match.is_some() && f.omni_match != object) as u64;
        let current_box = current.and_then(|c| f.boxes.iter().find(|(id, _)| *id == c)).map(|&(_, b)| b);
        on_current += current_box.is_some_and(|b| in_middle_half(&b, w, h)) as u64;
        if let Some(b) = current_box.filter(|b| b.x > 0.0 && b.y > 0.0 && b.right() < w && b.bottom() < h) {
            let c = b.center();
            offset += ((c.x - w / 2.0) / (w / 2.0)).hypot((c.y - h / 2.0) / (h / 2.0));
            centred += 1;
        }
        match (object, ptz_box) {
            (None, _) => unmatched += 1,
            (Some(_), Some(b)) => {
                visible += 1;
                fill += (b.h / h).min(1.0);
                on += on_target as u64;
            }
            (Some(_), None) => {}
        }
        trace.push(FollowTraceRow {
            t_s: f.t_s,
            job_s: f.t_s - f.since_s,
            track: f.track,
            origin_track: f.origin,
            object,
            ptz_box,
            on_target,
            omni_object: f.omni_match,
            track_centroid: f.track_centroid,
            track_velocity: f.track_velocity,
            pose: f.pose,
            moving: f.moving,
            target: f.target,
        });
    }
    let n = frames.len() as u64;
    let ratio = |a: u64, b: u64| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    let report = FollowReport {
        frames: n,
        on_target_ratio: ratio(on, n),
        mean_fill: if visible == 0 { 0.0 } else { fill / visible as f64 },
        visible_frames: visible,
        unmatched_frames: unmatched,
        targets: targets.len() as u64,
        handovers,
        acquisition_frames: acquisition,
        on_target_ratio_after_acquisition: ratio(on, n - acquisition),
        identity_switch_frames: switched,
        on_target_ratio_current_object: ratio(on_current, n),
        centre_offset_current_object: if centred == 0 { 0.0 } else { offset / centred as f64 },
        centred_frames: centred,
    };
    (report, trace)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(t_s: f64, track: u64, omni_match: Option<u64>, boxes: &[(u64, f64)]) -> FollowFrame {
        FollowFrame {
            t_s,
            since_s: 0.0,
            track,
            origin: track,
            boxes: boxes.iter().map(|&(id, cx)| (id, Rect::new(cx - 10.0, 90.0, 20.0, 20.0))).collect(),
            omni_match,
            track_centroid: Point2::new(0.0, 0.0),
            track_velocity: Point2::new(0.0, 0.0),
            pose: None,
            moving: true,
            target: None,
        }
    }

    #[test]
    fn follow_score_counts_acquisition_switches_and_fragments() {
        // 200x200 frame: middle half is x, y in [50, 150].
        let objects = BTreeMap::from([(10, 1)]);
        let frames = [
            // Track 10 on object 1: two frames of acquisition (off-centre, then out of view) ...
            frame(0.0, 10, Some(1), &[(1, 190.0)]),
            frame(0.04, 10, Some(1), &[]),
            // ... then on target twice, off once ...
            frame(0.08, 10, Some(1), &[(1, 100.0)]),
            frame(0.12, 10, Some(1), &[(1, 140.0)]),
            frame(0.16, 10, Some(1), &[(1, 160.0)]),
            // ... then the track switched to object 2, which the camera centres.
            frame(0.20, 10, Some(2), &[(1, 400.0), (2, 100.0)]),
            // Track 11 (omni scoring gave it no object) overlaps object 1: its target is object 1.
            frame(0.24, 11, Some(1), &[(1, 100.0)]),
            // Track 12 overlaps nothing: unmatched, a miss.
            frame(0.28, 12, None, &[(1, 100.0)]),
        ];
        let (r, trace) = score_follow(&objects, &frames, 200.0, 200.0);
        assert_eq!((r.frames, r.targets, r.unmatched_frames, r.visible_frames), (8, 3, 1, 6));
        assert!((r.on_target_ratio - 3.0 / 8.0).abs() < 1e-12, "{r:?}");
        assert_eq!(r.acquisition_frames, 2 + 1, "two before track 10's first hit, one for track 12");
        assert!((r.on_target_ratio_after_acquisition - 3.0 / 5.0).abs() < 1e-12, "{r:?}");
        assert_eq!(r.identity_switch_frames, 1);
        // Per current object the switched frame is on target (object 2 centred), and the
        // unmatched frame stays a miss.
        assert!((r.on_target_ratio_current_object - 4.0 / 8.0).abs() < 1e-12, "{r:?}");
        assert_eq!(trace.len(), 8);
        assert_eq!(trace[6].object, Some(1));
        assert_eq!(trace[7].object, None);
        assert!((r.mean_fill - 0.1).abs() < 1e-12);
        // Boxes wholly inside: frames 2–6 (frame 0's box touches the right edge, frame 7 has no
        // current object), centres 0, 0.4, 0.6, 0, 0 half frames off.
        assert_eq!(r.centred_frames, 5);
        assert!((r.centre_offset_current_object - 0.2).abs() < 1e-12, "{r:?}");
    }

    #[test]
    fn a_handed_over_follow_is_scored_against_the_object_it_began_on() {
        // Omni scoring matched track 10 to object 1 and its successor 13 to object 2.
        let objects = BTreeMap::from([(10, 1), (13, 2)]);
        let successor = |t_s, omni, boxes: &[(u64, f64)]| FollowFrame { origin: 10, ..frame(t_s, 13, Some(omni), boxes) };
        let frames = [
            frame(0.0, 10, Some(1), &[(1, 100.0)]),
            // The successor is on object 2, which the camera centres: off target, object 1 is
            // the follow's target.
            successor(0.04, 2, &[(1, 400.0), (2, 100.0)]),
            successor(0.08, 1, &[(1, 100.0)]),
        ];
        let (r, trace) = score_follow(&objects, &frames, 200.0, 200.0);
        assert_eq!((r.frames, r.targets, r.handovers, r.acquisition_frames, r.identity_switch_frames), (3, 1, 1, 0, 1), "{r:?}");
        assert!((r.on_target_ratio - 2.0 / 3.0).abs() < 1e-12, "{r:?}");
        assert_eq!(trace.iter().map(|t| (t.origin_track, t.object)).collect::<Vec<_>>(), vec![(10, Some(1)); 3]);
    }
}
