//! The PTZ loop core: single-threaded, no I/O. One call per PTZ frame ([`PtzPipeline::process`])
//! with the omni frame of the same instant, the PTZ frame and the driver's status; it schedules,
//! steers the camera through a `&mut dyn PtzDriver`, runs MOG2 on still frames, classifies the
//! largest blob and votes per object. Used by the lockstep evaluation and (later) the live service.
//!
//! Steering (DESIGN §3):
//! - **classify**: aim once at where the object will be when the camera has settled *and* MOG2 has
//!   warmed up (the lead, delay-aware by default, with `extra_s` = warm-up + a little), zoomed out
//!   from the zoom law by `classify_zoom_factor` so the object crosses the view over many frames
//!   (and capped by the object's estimated height, `classify_fill`: 1x on the simulated site);
//!   then HOLD still (never re-commanded) and classify every still frame's largest blob. The job
//!   ends when the object has crossed (enough votes and the blob gone), at `max_votes`, or when
//!   the scheduler ends it.
//! - **follow**: LUT + zoom law + lead, re-commanded every `follow_command_interval_s` whether
//!   or not the camera has settled. A command replans the move from the camera's current position
//!   *and speed*, so a steady stream of small corrections keeps the camera moving with its target;
//!   the earlier scheme (re-command only past a deadband) let every move brake to rest at a
//!   point the target had already left, then pay the latency again — a sawtooth that lagged.
//!   The delay-aware lead therefore predicts to the driver-measured *response* latency plus the
//!   travel time of the remaining gap ([`DelayEstimator::follow_horizon_s`]), not to the
//!   settle time of a move from rest. The track velocity is smoothed over the job (the Kalman
//!   velocity of a walking blob jitters frame to frame and the lead multiplies it), and the
//!   zoom changes only outside a hysteresis band (the omni box area is noisy). A followed
//!   pedestrian whose track moves on the ground like a vehicle, or a track that turns round,
//!   has switched objects: the follow ends ([`crate::ptz::follow_guard`]).
//! - **idle**: go home once.
//!
//! Why followed targets were off-centre (measured with `eval --follow-trace`, seed 201, 120 s,
//! pedestrians): once the camera is on its target it stays there (≈ 98 % of those frames on
//! target, a static offset of ≈ 0.9° right and 0.4° down from the parallax of aiming the LUT —
//! calibrated for ground points — at a blob centroid above the ground). Most misses are (1) omni
//! identity switches: the followed track jumps to another pedestrian walking the other way and
//! the camera follows the track, so ≈ 23 % of following frames show another object than the
//! one the track is scored on; (2) the acquisition slew from home or a classify pose (latency,
//! then up to 120 °/s, and the zoom), ≈ 0.6 s per job, ≈ 11 % of frames. The lead law matters little for
//! walkers at the follow zoom (a few frames of lag are inside the middle half) and more for
//! fast objects and tight zoom. Since then the heading check ([`crate::ptz::follow_guard`]), the
//! acquisition zoom cap (`follow_acquire_share`), the delay lead predicted on the ground and the
//! median-step velocity ([`crate::ptz::track_motion`]) took the four-seed mean on target from
//! 0.820 to 0.890 (README); what is left is the first slew of each follow (≈ 10 % of following
//! frames) and switches neither check sees (≈ 5 %).
//!
//! Votes: every classified frame records the PTZ-only answer (SVM picked by the H/W decider) and
//! the answers of *both* SVMs, so the hybrid answer (SVM picked by the omni verdict,
//! [`HybridRouting`]) can be decided
//! when the omni class becomes known — usually after the PTZ has seen the object, since the omni
//! class is final only when the track leaves the region. Once that answer is published
//! ([`PtzEvent::PtzClassified`] with an omni class, or [`PtzEvent::HybridDecided`]) its tally
//! is kept as published ([`PtzPipeline::answer_votes`]): the evaluation scores what was said.
//! A decided track whose ground speed then changes fivefold has gone over to another object: its
//! later votes do not count ([`crate::ptz::identity_watch`], [`PtzEvent::VotesStopped`]).
//!
//! Driver errors never stop the loop: they are recorded in the state and as events, and the
//! command is retried on a later frame.

use crate::class::ObjectClass;
use crate::classify::svm::{PtzClassifier, PtzExtractors, PtzRoute};
use crate::classify::ClassifyError;
use crate::driver::{DriverError, PtzDriver, PtzPose, PtzStatus};
use crate::geom::{angle_diff_deg, Point2, Rect};
use crate::image::BgrImage;
use crate::mapping::lead::{DelayEstimator, LeadMode};
use crate::mapping::lut::{Lookup, Lut};
use crate::mapping::zoom::ZoomLaw;
use crate::omni::pipeline::{OmniEvent, OmniFrame, OmniTrack};
use crate::ptz::entry::{direction_of, entry_aim, view_half_angles, zoom_to_fill, zoom_to_hold, GroundTrack};
use crate::ptz::follow_guard::{FollowGuard, FollowGuardConfig, Switched};
use crate::ptz::hybrid_route::{HybridRouting, OmniVerdict};
use crate::ptz::identity_watch::IdentityWatch;
use crate::ptz::foreground::{ForegroundError, ForegroundParams, ForegroundResult, PtzBlob, PtzForeground};
use crate::ptz::track_motion::TrackMotion;
use crate::ptz::scheduler::{ClassifyOrder, Job, ScheduleEvent, Scheduler, SchedulerConfig, SchedulerError};
use crate::track::tracker::TrackState;
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use thiserror::Error;

/// Errors that stop the PTZ loop (driver errors do not: see the module docs).
#[derive(Debug, Error)]
pub enum PtzLoopError {
    #[error("PTZ loop config: {name}: {reason}")]
    Config { name: &'static str, reason: String },
    #[error(transparent)]
    Scheduler(#[from] SchedulerError),
    #[error(transparent)]
    Foreground(#[from] ForegroundError),
    #[error("PTZ loop classify: {0}")]
    Classify(#[from] ClassifyError),
}

/// Settings of the PTZ loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PtzLoopConfig {
    pub scheduler: SchedulerConfig,
    pub lead: LeadMode,
    pub foreground: ForegroundParams,
    /// Omni frame rate (the track velocities are per omni frame).
    pub fps: f64,
    /// Zoom while following (the paper saw zoom delays lose fast cars).
    pub follow_zoom: bool,
    /// Classify jobs zoom to this fraction of the zoom law (wider view: more frames per crossing).
    pub classify_zoom_factor: f64,
    /// Longest extra lead of a classify aim for the object to enter the view from outside
    /// (slow or distant objects would otherwise make the camera wait for seconds). Off (0) by
    /// default: on `eval --seconds 120 --seed 201` a 1.5 s cap classified 34 of 65 objects
    /// against 38 without (the longer wait loses more objects than the cleaner blobs win).
    pub classify_entry_max_s: f64,
    /// Re-aims of a classify job whose object already stood in the view once the camera settled.
    /// Off (0) by default: one re-aim (with a 1 s entry cap) classified only 28 of 65 objects.
    pub classify_max_reaims: u32,
    /// Classify aim: `Some(margin_s)` places the view so the object, when the camera has
    /// settled, stands this many seconds of its motion outside the view's upstream edge and
    /// walks in ([`crate::ptz::entry`]); `None`: the lead's aim point (`lead`, `extra_s`).
    pub classify_entry_margin_s: Option<f64>,
    /// `Some(r)`: a classify job keeps the current still view when its object will cross it and
    /// the view is at most `r` times wider than the job's zoom (see `holds_view`); objects that
    /// cross the view while the PTZ is idle are classified in passing too. `None`: every job aims.
    pub classify_hold_zoom_ratio: Option<f64>,
    /// A classify view zooms in at most so far that the object's estimated angular height
    /// ([`crate::ptz::entry::GroundTrack::height_deg`]) fills this share (0, 1] of the frame
    /// height. The zoom law is fitted on cars by omni box *area*, and a pedestrian's small area
    /// asked for 2–3x where, passing under the cameras, it stood taller than the frame (only 7
    /// of 26 pedestrian jobs got a vote on their object). Seeds 201–204, 120 s
    /// (`examples/hybrid_diag.rs`), objects with a PTZ vote / hybrid right: no cap 184 / 155,
    /// 0.7: 186 / 157, 0.5: 190 / 160, 0.35: 194 / 164, 0.25: 197 / 168, 0.18: 200 / 170,
    /// 0.12: 201 / 171 — the same as never zooming in (`classify_zoom_factor` 0.05): on this
    /// site every classify view is best at 1x. The cap still lets a far object on a larger site
    /// be zoomed until it is 12 % of the frame high (92 px, under the 120 px HOG window).
    pub classify_fill: f64,
    /// Centre the classify view on the object's predicted ground path
    /// ([`crate::ptz::entry::entry_aim`]); `false`: the step ahead in pan/tilt only. Off by
    /// default: it gave pedestrian jobs a vote more often (16 of 24 against 10 of 25 with the
    /// 0.35 fill cap, seeds 201–204) but fewer objects right overall (161 against 164); with
    /// the default cap (all views at 1x): 205 objects with a vote against 201, 170 right
    /// against 171.
    pub classify_aim_on_path: bool,
    /// A view is kept for a classify job (`classify_hold_zoom_ratio`) only when the object's
    /// predicted path crosses this middle share (0, 1] of it on both axes. 0.92 is about the
    /// old fixed 32 px margin; the middle half (0.5), meant to keep big objects whole, kept
    /// fewer views for passing objects: 176 objects with a vote against 190 (seeds 201–204);
    /// 0.8 with the default cap: 198 / 167 right against 201 / 171.
    pub classify_hold_middle: f64,
    /// Follow jobs zoom to this fraction of the zoom law: the law frames the object tightly, and a
    /// tight frame loses the target at the first prediction error of a slow camera.
    pub follow_zoom_factor: f64,
    /// Follow re-commands at this cadence, seconds (a steady stream of small corrections keeps a
    /// moving camera moving; see the module docs).
    pub follow_command_interval_s: f64,
    /// Weight of each new track velocity in the follow job's running mean (1: no smoothing).
    pub follow_velocity_smoothing: f64,
    /// The follow's velocity is the median of the track's last this many centroid steps
    /// ([`crate::ptz::track_motion`]), once it has half as many; 0: the Kalman velocity. The
    /// Kalman velocity follows every jump of the blob's centroid, and a lead multiplies it.
    pub follow_velocity_window: usize,
    /// The follow zoom changes only when the zoom law's value differs from the held one by more
    /// than this fraction (the omni box area is noisy; every zoom change costs sharpness).
    pub follow_zoom_hysteresis: f64,
    /// While following, the commanded zoom is capped where the target's current direction
    /// (LUT) would leave this share (0, 1] of the half view ([`zoom_to_hold`]): a camera slewing
    /// onto a new target arrives wide and zooms in as it centres, instead of arriving zoomed
    /// and losing the target in the overshoot. `None`: the zoom law from the first command.
    /// Pedestrian follow, seeds 201–204 (README): off 0.864 on target, 0.35 0.881; with the
    /// later follow changes 0.25 / 0.35 / 0.5 give 0.891 / 0.889 / 0.889.
    pub follow_acquire_share: Option<f64>,
    /// Height of the PTZ above the ground, metres: turns the LUT's ground track (in camera
    /// heights) into metres per second for `follow_pedestrian_max_speed_m_s`. `None`: unknown,
    /// that check is off.
    pub mount_height_m: Option<f64>,
    /// A followed pedestrian whose track's ground speed, median over the last
    /// `follow_speed_window` omni frames, exceeds this is on another object: the omni track
    /// switched to a passing vehicle, and the camera would follow a car under a pedestrian label.
    /// The follow ends and that track is not followed again (its label is no longer valid).
    /// 0: off. Pedestrians walk 1–2 m/s, vehicles here drive 6–15 m/s; the threshold sits
    /// above what walkers reach *as measured*: the LUT ground speed of a blob centroid far from
    /// the camera is noisy (pedestrians on seeds 201–203: median 1.3–2.4 m/s, but the 90th
    /// percentile of single frames up to 6.4). Pedestrian follow, `eval --seconds 120
    /// --target-class pedestrian`, seeds 201 / 202 / 203 / 204: on target 0.756 / 0.673 /
    /// 0.718 / 0.780 without the check, 0.741 / 0.816 / 0.847 / 0.876 with it (7 m/s, 16
    /// frames); 4 m/s over 8 frames in a row also ended follows of walkers.
    pub follow_pedestrian_max_speed_m_s: f64,
    /// `Some(r)`: a vote cast after a track's omni class is decided counts only while the
    /// track's ground speed (LUT, median centroid step) is within a factor `r` of its speed at
    /// the decision. A track whose speed changes that much has gone over to another object
    /// (a motorcycle's track that went on with a walker it passed), and the PTZ would vote on
    /// that object under the first one's class. `None`: every vote counts.
    pub vote_speed_ratio: Option<f64>,
    /// How the omni verdict picks the hybrid answer's SVM ([`HybridRouting`]).
    pub hybrid_routing: HybridRouting,
    /// The omni camera's image circle (centre, radius in omni pixels), when it is known. A
    /// followed track whose box reaches it is leaving the omni view: its blob is cut by the
    /// circle, so its centroid slides along the edge and its box shrinks while the object drives
    /// on. The follow then takes the target's range from its last uncut ground track (dead
    /// reckoning) and its bearing from the cut track, and holds its zoom. `None`: no such check
    /// (the track as it is).
    pub omni_circle: Option<(Point2, f64)>,
    /// Omni frames of that median (a 0.64 s window at 25 fps).
    pub follow_speed_window: usize,
    /// A followed track whose mean velocity over the last `follow_reversal_window` omni frames
    /// points back against its mean over the `follow_reversal_history` frames before (cosine
    /// below `follow_reversal_cos`, both means at least `follow_reversal_min_speed_px` omni px
    /// per frame) has turned round: the tracker handed it to an object coming the other way
    /// (two walkers meeting head-on). The follow ends and that track is not followed again.
    /// 0 (window): off. Chosen offline on the follow traces of seeds 201–204 (`eval --seconds
    /// 120 --target-class pedestrian --follow-trace`): 12 / 24 frames, −0.3, 0.3 px/frame cut
    /// 5 of 31 follows, 4 of them within a second of a switch; 0.5 px/frame missed most, 8
    /// recent frames cut a far walker whose 0.3 px/frame velocity is mostly noise. Measured
    /// end to end in the README.
    pub follow_reversal_window: usize,
    pub follow_reversal_history: usize,
    pub follow_reversal_cos: f64,
    pub follow_reversal_min_speed_px: f64,
    /// The heading check of a new follow starts from its track's velocities before the follow
    /// ([`FollowGuardConfig::reversal_prehistory`]). On (default): on seed 207 two pedestrian
    /// follows began on tracks that had gone from their walker to one coming the other way just
    /// before their class was decided, and the camera followed the wrong walker for 22 s
    /// (`hybrid_diag` seeds 205–208, standby 1.5 s: on target 0.810 → 0.906 (seed 207 0.414 →
    /// 0.799), on-target frames 4307 → 4692; seeds 201–204 unchanged, frame for frame).
    pub follow_reversal_prehistory: bool,
    /// A classify job also ends when its object, predicted (LUT) inside the still, warmed-up view,
    /// has had no blob there for this many consecutive frames: a spurious omni track (a ghost, a
    /// fragment) has no object to show, and waiting out `classify_max_s` kept the camera from the
    /// objects behind it. 0: off. Measured (`eval --seconds 120`, seeds 201–204): 20 frames
    /// classified 41/56/42/45 objects, hybrid 58.5/67.1/46.4/63.3 %, against 41/55/42/45 and
    /// 58.5/65.7/46.4/63.3 % without. Counting frames without a *vote* instead (an object cut by
    /// the frame edge while it walks in has a blob but no vote) ended good jobs: 43/54/39/45,
    /// 60.0/64.2/37.6/63.3 %.
    pub classify_unseen_frames: u32,
    /// A classify job ends once it has this many votes and the blob is gone...
    pub min_votes: u32,
    /// ...for this many still frames, or when it reaches `max_votes`.
    pub blob_gone_frames: u32,
    pub max_votes: u32,
    /// A blob belongs to a track when the track's position, mapped into the PTZ frame (LUT +
    /// pinhole model), lies in the blob's box grown by this fraction of its width and height.
    /// A wide margin lets a track claim the blob of a neighbour when its own object has none
    /// (13 of 30 wrong hybrid answers had most votes from other objects' blobs or none). Seeds
    /// 201–204, 120 s, objects with a PTZ vote / hybrid right / system right: 0.5: 201 / 171 /
    /// 210, 0.2: 200 / 173 / 213, 0: 195 / 169 / 214. With the current tracker and models
    /// (hybrid right / voted, system right): 0.1: 178 / 182, 238; 0.2: 179 / 183, 238; 0.35:
    /// 177 / 184, 235.
    pub assoc_margin: f64,
    /// Blobs closer than this to the frame edge (px) are not classified: the object is cut off,
    /// so neither its H/W nor its HOG describes its class.
    pub edge_margin_px: f64,
    /// Most tracks whose votes, omni class and decision the loop keeps (oldest ids go first),
    /// so a service running for months holds a bounded map; `None`: all (the lockstep
    /// evaluation scores every track's votes at the end).
    pub vote_retention: Option<usize>,
    /// The PTZ's horizontal field of view at 1x (deadband, zoom clamp) and zoom range.
    pub hfov_1x_deg: f64,
    pub zoom_max: f64,
    pub home: PtzPose,
    /// Prior of the move-time model until moves have been measured (latency, speed).
    pub prior_latency_s: f64,
    pub prior_speed_deg_s: f64,
}

impl Default for PtzLoopConfig {
    fn default() -> Self {
        Self {
            scheduler: SchedulerConfig::default(),
            lead: LeadMode::Delay { extra_s: 0.3 },
            foreground: ForegroundParams::default(),
            fps: 25.0,
            follow_zoom: true,
            classify_zoom_factor: 0.35,
            classify_entry_max_s: 0.0,
            classify_max_reaims: 0,
            classify_entry_margin_s: Some(0.2),
            classify_hold_zoom_ratio: Some(4.0),
            classify_fill: 0.12,
            classify_aim_on_path: false,
            classify_hold_middle: 0.92,
            follow_zoom_factor: 0.5,
            follow_command_interval_s: 0.08,
            follow_velocity_smoothing: 0.3,
            follow_velocity_window: 12,
            follow_zoom_hysteresis: 0.25,
            follow_acquire_share: Some(0.35),
            mount_height_m: None,
            follow_pedestrian_max_speed_m_s: 7.0,
            vote_speed_ratio: Some(5.0),
            hybrid_routing: HybridRouting::default(),
            omni_circle: None,
            follow_speed_window: 16,
            follow_reversal_window: 12,
            follow_reversal_history: 24,
            follow_reversal_cos: -0.3,
            follow_reversal_min_speed_px: 0.3,
            follow_reversal_prehistory: true,
            classify_unseen_frames: 20,
            min_votes: 5,
            blob_gone_frames: 3,
            max_votes: 20,
            assoc_margin: 0.2,
            edge_margin_px: 4.0,
            vote_retention: Some(4096),
            hfov_1x_deg: 55.0,
            zoom_max: 24.0,
            home: PtzPose { pan_deg: 0.0, tilt_deg: -19.0, zoom: 1.0 },
            prior_latency_s: 0.3,
            prior_speed_deg_s: 60.0,
        }
    }
}

impl PtzLoopConfig {
    pub fn validate(&self) -> Result<(), PtzLoopError> {
        let bad = |name, reason: &str| Err(PtzLoopError::Config { name, reason: reason.into() });
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return bad("fps", "must be > 0");
        }
        if !(self.classify_zoom_factor > 0.0 && self.classify_zoom_factor <= 1.0) {
            return bad("classify_zoom_factor", "must be in (0, 1]");
        }
        if !(self.follow_command_interval_s.is_finite() && self.follow_command_interval_s >= 0.0) {
            return bad("follow_command_interval_s", "must be ≥ 0");
        }
        if !(self.follow_velocity_smoothing > 0.0 && self.follow_velocity_smoothing <= 1.0) {
            return bad("follow_velocity_smoothing", "must be in (0, 1]");
        }
        if !(self.follow_zoom_hysteresis.is_finite() && self.follow_zoom_hysteresis >= 0.0) {
            return bad("follow_zoom_hysteresis", "must be ≥ 0");
        }
        if self.follow_acquire_share.is_some_and(|s| !(s > 0.0 && s <= 1.0)) {
            return bad("follow_acquire_share", "must be in (0, 1]");
        }
        if self.classify_entry_margin_s.is_some_and(|m| !(m.is_finite() && m >= 0.0)) {
            return bad("classify_entry_margin_s", "must be finite and ≥ 0");
        }
        if !(self.classify_fill > 0.0 && self.classify_fill <= 1.0) {
            return bad("classify_fill", "must be in (0, 1]");
        }
        if !(self.classify_hold_middle > 0.0 && self.classify_hold_middle <= 1.0) {
            return bad("classify_hold_middle", "must be in (0, 1]");
        }
        if self.mount_height_m.is_some_and(|h| !(h.is_finite() && h > 0.0)) {
            return bad("mount_height_m", "must be finite and > 0");
        }
        if !(self.follow_pedestrian_max_speed_m_s.is_finite() && self.follow_pedestrian_max_speed_m_s >= 0.0) {
            return bad("follow_pedestrian_max_speed_m_s", "must be finite and ≥ 0 (0: off)");
        }
        if self.vote_speed_ratio.is_some_and(|r| !(r.is_finite() && r > 1.0)) {
            return bad("vote_speed_ratio", "must be finite and > 1");
        }
        if self.follow_speed_window == 0 {
            return bad("follow_speed_window", "must be ≥ 1");
        }
        if self.follow_reversal_window > 0 && self.follow_reversal_history == 0 {
            return bad("follow_reversal_history", "must be ≥ 1 when follow_reversal_window is on");
        }
        if !(self.follow_reversal_cos >= -1.0 && self.follow_reversal_cos <= 1.0) {
            return bad("follow_reversal_cos", "must be in [−1, 1]");
        }
        if !(self.follow_reversal_min_speed_px.is_finite() && self.follow_reversal_min_speed_px >= 0.0) {
            return bad("follow_reversal_min_speed_px", "must be finite and ≥ 0");
        }
        if self.vote_retention == Some(0) {
            return bad("vote_retention", "must keep at least one track");
        }
        if self.max_votes == 0 || self.min_votes > self.max_votes {
            return bad("min_votes/max_votes", "need 1 ≤ max_votes and min_votes ≤ max_votes");
        }
        if !(self.assoc_margin >= 0.0 && self.assoc_margin.is_finite() && self.edge_margin_px >= 0.0 && self.edge_margin_px.is_finite()) {
            return bad("assoc_margin/edge_margin_px", "must be finite and ≥ 0");
        }
        if !(self.hfov_1x_deg > 0.0 && self.hfov_1x_deg < 180.0 && self.zoom_max >= 1.0) {
            return bad("hfov_1x_deg/zoom_max", "need 0 < hfov < 180 and zoom_max ≥ 1");
        }
        self.scheduler.validate()?;
        self.foreground.validate()?;
        Ok(())
    }
}

/// Votes of one object over its PTZ frames.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PtzVotes {
    pub frames: u32,
    /// Per class (index [`ObjectClass::index`]) of the PTZ-only answers.
    pub ptz_only: [u32; 4],
    /// Answers of the pedestrian/motorcycle SVM and of the car/van SVM on every frame.
    pub ped_moto_svm: [u32; 4],
    pub car_van_svm: [u32; 4],
    /// Frames the decider sent to the car/van SVM.
    pub decider_car_van: u32,
}

fn argmax(v: &[u32; 4]) -> Option<ObjectClass> {
    let (i, &n) = v.iter().enumerate().max_by_key(|(i, &n)| (n, std::cmp::Reverse(*i)))?;
    (n > 0).then(|| ObjectClass::ALL[i])
}

impl PtzVotes {
    pub fn ptz_only_class(&self) -> Option<ObjectClass> {
        argmax(&self.ptz_only)
    }
    /// The SVM group of the hybrid answer ([`HybridRouting::route`]; the decider's pick is
    /// this tally's majority).
    pub fn hybrid_route(&self, omni: &OmniVerdict, routing: &HybridRouting) -> PtzRoute {
        routing.route(omni, (self.frames > 0).then(|| self.ptz_only_route()))
    }
    /// The hybrid answer: the votes of the SVM the omni side picks, with the omni votes for
    /// that group's classes weighed in ([`HybridRouting::class_in`]). A tie goes to the omni
    /// side's class in that group (the omni side chose this SVM, and the SVM did not decide),
    /// not to whichever class comes first in the index order.
    pub fn hybrid_class(&self, omni: &OmniVerdict, routing: &HybridRouting) -> Option<ObjectClass> {
        let route = self.hybrid_route(omni, routing);
        let v = match route {
            PtzRoute::PedestrianMotorcycle => &self.ped_moto_svm,
            PtzRoute::CarVan => &self.car_van_svm,
        };
        routing.class_in(route, omni, v)
    }
    /// The route the PTZ-only decider picked most often.
    pub fn ptz_only_route(&self) -> PtzRoute {
        if 2 * self.decider_car_van > self.frames {
            PtzRoute::CarVan
        } else {
            PtzRoute::PedestrianMotorcycle
        }
    }
}

/// What the PTZ loop reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum PtzEvent {
    Schedule(ScheduleEvent),
    /// A classify job ended with at least one classified frame. `hybrid` is set when the omni
    /// class was already known (else see [`PtzEvent::HybridDecided`]).
    PtzClassified { track_id: u64, t_s: f64, ptz_only: Option<ObjectClass>, hybrid: Option<ObjectClass>, votes: PtzVotes },
    /// The omni class of a PTZ-classified object became known: the hybrid answer, and the tally
    /// it was decided on.
    HybridDecided { track_id: u64, t_s: f64, omni: ObjectClass, hybrid: Option<ObjectClass>, votes: PtzVotes },
    DriverFailed { t_s: f64, error: String },
    /// A decided track's ground speed left the range of its speed when its class was decided
    /// (`speed_ratio`, now over then; [`crate::ptz::identity_watch`]): it is taken to be on
    /// another object, and its later PTZ votes do not count.
    VotesStopped { track_id: u64, t_s: f64, speed_ratio: f64 },
}

/// Serialisable snapshot for the dashboard.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PtzState {
    pub t_s: f64,
    pub job: Job,
    pub pose: Option<PtzPose>,
    pub moving: bool,
    pub target: Option<PtzPose>,
    pub last_blob: Option<Rect>,
    /// Most recent skipped jobs (track id, reason), newest last.
    pub skipped: Vec<(u64, &'static str)>,
    pub last_driver_error: Option<String>,
    /// The move-time model: (latency s, s per degree).
    pub move_model: (f64, f64),
    pub classify_queue: Vec<u64>,
}

/// What one frame produced.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PtzOutput {
    pub events: Vec<PtzEvent>,
    /// This frame was still, past warm-up, and its largest blob was classified.
    pub classified: Option<(Rect, crate::classify::svm::PtzAnswer)>,
    /// Every blob matched to a track this frame, to vote for it (the job's and those in
    /// passing); `counted` says whether it did.
    pub votes_cast: Vec<CastVote>,
}

/// One blob's vote for a track, as the evaluation's diagnosis sees it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CastVote {
    pub track_id: u64,
    pub bbox: Rect,
    /// The track's ground speed now over its speed when its omni class was decided (`None`:
    /// not decided yet, or no ground speed).
    pub speed_ratio: Option<f64>,
    /// Whether the vote was counted (not once the track is doubted, `vote_speed_ratio`).
    pub counted: bool,
    /// Decision values of the pedestrian/motorcycle and the car/van SVM (> 0: the route's
    /// positive class), when counted.
    pub decisions: Option<[f64; 2]>,
    /// Foreground pixels over the box's area, for the diagnosis (measured: it does not tell a
    /// blob of two merged objects from one object's; README, "the omni votes of each SVM
    /// group").
    pub fill: f64,
}

/// The PTZ loop (module docs).
pub struct PtzPipeline<'m> {
    cfg: PtzLoopConfig,
    lut: &'m Lut,
    zoom_law: ZoomLaw,
    models: &'m PtzClassifier,
    ex: PtzExtractors,
    fg: PtzForeground,
    sched: Scheduler,
    delay: DelayEstimator,
    /// The last pose commanded.
    target: Option<PtzPose>,
    /// A move commanded from rest, not yet settled: (time, from, to), for the move-time model.
    cmd: Option<(f64, PtzPose, PtzPose)>,
    /// A move commanded from rest whose first motion is awaited: (time, from), for the response
    /// latency; and the time of the previous driver status (the motion began since then).
    response: Option<(f64, PtzPose)>,
    last_status_s: Option<f64>,
    /// The running follow job's aim state.
    follow: Option<FollowAim>,
    /// The job the current target was computed for (classify aims once per job).
    aimed_for: Option<Job>,
    went_home: bool,
    /// The classify job's first still frame was checked for the object already in view, and
    /// how often the job re-aimed because it was.
    checked_view: bool,
    reaims: u32,
    /// The job as of the last omni frame ingested (a change finalises a classify job, whether
    /// the scheduler or an operator command changed it).
    job_seen: Job,
    was_moving: bool,
    pose: Option<PtzPose>,
    last_blob: Option<Rect>,
    blob_gone: u32,
    job_votes: u32,
    /// Consecutive still frames of the classify job with its object predicted in view and no blob.
    unseen_in_view: u32,
    /// Whether the followed track is still on its object (speed, heading), and its settings
    /// (from `cfg`, built once).
    guard: FollowGuard,
    guard_cfg: FollowGuardConfig,
    /// Median centroid steps of every live track (the follow's velocity).
    motion: TrackMotion,
    votes: BTreeMap<u64, PtzVotes>,
    /// Tracks that entered the classification region and are still live: any of them crossing
    /// the still view is classified, not only the job's.
    entered: BTreeSet<u64>,
    /// Frame index of each track's last matched blob (for tracks classified in passing).
    last_seen: BTreeMap<u64, u64>,
    frame: u64,
    /// Each decided track's omni verdict.
    omni_verdicts: BTreeMap<u64, OmniVerdict>,
    /// Whether each decided track is still on its object (`vote_speed_ratio`).
    identity: IdentityWatch,
    decided: BTreeMap<u64, bool>,
    /// The tally each published hybrid answer was decided on.
    published: BTreeMap<u64, PtzVotes>,
    skipped: Vec<(u64, &'static str)>,
    last_error: Option<String>,
    out: PtzOutput,
    t_s: f64,
}

impl<'m> PtzPipeline<'m> {
    pub fn new(cfg: PtzLoopConfig, lut: &'m Lut, models: &'m PtzClassifier) -> Result<Self, PtzLoopError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            lut,
            zoom_law: lut.zoom_law().copied().unwrap_or_else(ZoomLaw::paper_default),
            models,
            ex: PtzExtractors::new()?,
            fg: PtzForeground::new(cfg.foreground)?,
            sched: Scheduler::new(cfg.scheduler)?,
            delay: DelayEstimator::new(cfg.prior_latency_s, cfg.prior_speed_deg_s),
            target: None,
            cmd: None,
            response: None,
            last_status_s: None,
            follow: None,
            aimed_for: None,
            went_home: false,
            checked_view: false,
            reaims: 0,
            job_seen: Job::Idle,
            was_moving: false,
            pose: None,
            last_blob: None,
            blob_gone: 0,
            job_votes: 0,
            unseen_in_view: 0,
            guard: FollowGuard::default(),
            guard_cfg: FollowGuardConfig {
                pedestrian_max_speed_m_s: cfg.follow_pedestrian_max_speed_m_s,
                speed_window: cfg.follow_speed_window,
                reversal_window: cfg.follow_reversal_window,
                reversal_history: cfg.follow_reversal_history,
                reversal_cos: cfg.follow_reversal_cos,
                reversal_min_speed_px: cfg.follow_reversal_min_speed_px,
                reversal_prehistory: cfg.follow_reversal_prehistory,
            },
            motion: TrackMotion::new(cfg.follow_velocity_window),
            votes: BTreeMap::new(),
            entered: BTreeSet::new(),
            last_seen: BTreeMap::new(),
            frame: 0,
            omni_verdicts: BTreeMap::new(),
            identity: IdentityWatch::new(cfg.vote_speed_ratio),
            decided: BTreeMap::new(),
            published: BTreeMap::new(),
            skipped: Vec::new(),
            last_error: None,
            out: PtzOutput::default(),
            t_s: 0.0,
        })
    }

    pub fn scheduler(&self) -> &Scheduler {
        &self.sched
    }
    /// Votes of every object the PTZ classified so far (what the scheduler counts).
    pub fn votes(&self) -> &BTreeMap<u64, PtzVotes> {
        &self.votes
    }
    /// The tally behind a track's answer: the one its hybrid answer was published with, once it
    /// was (frames classified later still count for the scheduler, not for the answer), else
    /// the tally so far.
    pub fn answer_votes(&self, track_id: u64) -> Option<&PtzVotes> {
        self.published.get(&track_id).or_else(|| self.votes.get(&track_id))
    }
    /// Every foreground blob of the last still frame past warm-up, largest first.
    pub fn blobs(&self) -> &[crate::ptz::foreground::PtzBlob] {
        self.fg.blobs()
    }
    pub fn delay_model(&self) -> &DelayEstimator {
        &self.delay
    }

    pub fn state(&self) -> PtzState {
        PtzState {
            t_s: self.t_s,
            job: self.sched.job(),
            pose: self.pose,
            moving: self.was_moving,
            target: self.target,
            last_blob: self.last_blob,
            skipped: self.skipped.clone(),
            last_driver_error: self.last_error.clone(),
            move_model: self.delay.coefficients(),
            classify_queue: self.sched.classify_queue(),
        }
    }

    /// Operator action: the class to follow (`None`: stop following).
    pub fn set_target_class(&mut self, class: Option<ObjectClass>, t_s: f64) -> Vec<PtzEvent> {
        self.sched.set_target_class(class, t_s).into_iter().map(PtzEvent::Schedule).collect()
    }

    /// One PTZ frame (module docs). `status` is the driver's status for this frame's exposure.
    pub fn process(
        &mut self,
        t_s: f64,
        omni: &OmniFrame,
        frame: &BgrImage,
        status: Result<PtzStatus, DriverError>,
        driver: &mut dyn PtzDriver,
    ) -> Result<&PtzOutput, PtzLoopError> {
        self.out = PtzOutput::default();
        self.t_s = t_s;
        self.ingest_omni(t_s, omni);
        // Driver status: settle times feed the move-time model.
        let (moving, pose) = match &status {
            Ok(s) => (s.moving, Some(s.pose)),
            Err(e) => {
                self.driver_failed(t_s, e);
                (true, self.pose)
            }
        };
        if let (true, false, Some((t_cmd, from, to))) = (self.was_moving, moving, self.cmd) {
            self.delay.observe(pose_distance_deg(from, to), t_s - t_cmd);
            self.cmd = None;
        }
        if let (Some((t_cmd, from)), Ok(s)) = (self.response, &status) {
            if pose_distance_deg(from, s.pose) > RESPONSE_MOTION_DEG {
                // The motion began between the previous status and this one: take the middle.
                let since = self.last_status_s.filter(|&p| p >= t_cmd).unwrap_or(t_cmd);
                self.delay.observe_response(0.5 * (since + t_s) - t_cmd);
                self.response = None;
            } else if !moving {
                self.response = None; // a null move
            }
        }
        if status.is_ok() {
            self.last_status_s = Some(t_s);
        }
        self.was_moving = moving;
        self.pose = pose;
        self.check_follow_identity(t_s, omni);
        self.steer(t_s, omni, driver, (frame.width as f64, frame.height as f64));
        // Foreground and classification on still frames of a classify or follow job.
        self.frame += 1;
        let r = self.fg.feed(frame, moving)?;
        if let ForegroundResult::Ready { blob } = r {
            match (blob, self.sched.job()) {
                (_, Job::Classify { track_id, .. }) => self.classify_in_view(frame, omni, Some(track_id))?,
                (_, Job::Idle | Job::Standby { .. }) if self.cfg.classify_hold_zoom_ratio.is_some() => self.classify_in_view(frame, omni, None)?,
                (Some(b), Job::Follow { track_id, .. }) => {
                    self.last_blob = Some(b.bbox);
                    self.blob_gone = 0;
                    if let Some(a) = self.classify_blob(frame, b, track_id)? {
                        self.job_votes += 1;
                        self.out.classified = Some((b.bbox, a));
                    }
                }
                (None, _) => {
                    self.last_blob = None;
                    self.blob_gone += 1;
                }
                _ => self.last_blob = Some(blob.map(|b| b.bbox).unwrap_or_default()),
            }
            self.finish_passing(t_s);
        }
        if let Job::Classify { track_id, .. } = self.sched.job() {
            let crossed = self.job_votes >= self.cfg.min_votes && self.blob_gone >= self.cfg.blob_gone_frames;
            let unseen = self.cfg.classify_unseen_frames > 0 && self.unseen_in_view >= self.cfg.classify_unseen_frames;
            if crossed || unseen || self.job_votes >= self.cfg.max_votes {
                let reason = if crossed {
                    "object crossed the view"
                } else if unseen {
                    "no blob where the object should be"
                } else {
                    "enough votes"
                };
                let ev = self.sched.classify_done(track_id, t_s, reason);
                self.finish_classify(track_id, t_s);
                self.job_votes = 0;
                self.blob_gone = 0;
                self.unseen_in_view = 0;
                self.push_schedule(ev);
            }
        }
        Ok(&self.out)
    }

    /// An omni frame for which no PTZ frame is processed (the caller fell behind): the scheduler
    /// and the omni classes still see it, so no region entry or omni class is missed. Returns
    /// what it produced (schedule events, hybrid answers, a finished classify job).
    pub fn observe_omni(&mut self, t_s: f64, omni: &OmniFrame) -> Vec<PtzEvent> {
        self.out = PtzOutput::default();
        self.t_s = t_s;
        self.ingest_omni(t_s, omni);
        std::mem::take(&mut self.out.events)
    }

    /// Operator action: follow jobs on or off.
    pub fn set_follow_enabled(&mut self, enabled: bool, t_s: f64) -> Vec<PtzEvent> {
        self.sched.set_follow_enabled(enabled, t_s).into_iter().map(PtzEvent::Schedule).collect()
    }

    /// Operator action: zoom by the zoom law while following (else keep the current zoom).
    pub fn set_follow_zoom(&mut self, enabled: bool) {
        self.cfg.follow_zoom = enabled;
    }

    pub fn config(&self) -> &PtzLoopConfig {
        &self.cfg
    }

    /// Someone else moved the camera (an operator's point or home command): the current job is
    /// aimed afresh, and idle sends the camera home again, once the loop steers again.
    pub fn release_aim(&mut self) {
        self.aimed_for = None;
        self.target = None;
        self.follow = None;
        self.went_home = false;
    }

    /// Omni classes (for hybrid answers), the scheduler, and the end of a classify job.
    fn ingest_omni(&mut self, t_s: f64, omni: &OmniFrame) {
        for e in &omni.events {
            if let OmniEvent::Classified { track_id, class: Some(c), votes, .. } = *e {
                let verdict = OmniVerdict { class: c, votes };
                self.omni_verdicts.insert(track_id, verdict);
                if let Some(v) = omni.tracks.iter().find(|t| t.id == track_id).and_then(|t| self.ground_speed(t)) {
                    self.identity.decided(track_id, v);
                }
                if let (Some(&v), false) = (self.votes.get(&track_id), self.decided.get(&track_id).copied().unwrap_or(false)) {
                    self.decided.insert(track_id, true);
                    self.published.insert(track_id, v);
                    self.out.events.push(PtzEvent::HybridDecided { track_id, t_s, omni: c, hybrid: v.hybrid_class(&verdict, &self.cfg.hybrid_routing), votes: v });
                }
            }
        }
        for e in &omni.events {
            match *e {
                OmniEvent::EnteredRegion { track_id, .. } => {
                    self.entered.insert(track_id);
                }
                OmniEvent::Lost { track_id, .. } => {
                    self.entered.remove(&track_id);
                    self.last_seen.remove(&track_id);
                }
                _ => {}
            }
        }
        if self.entered.len() > omni.tracks.len() {
            let live: BTreeSet<u64> = omni.tracks.iter().map(|t| t.id).collect();
            self.entered.retain(|id| live.contains(id));
            self.last_seen.retain(|id, _| live.contains(id));
        }
        if let Some(cap) = self.cfg.vote_retention {
            keep_newest(&mut self.votes, cap);
            keep_newest(&mut self.omni_verdicts, cap);
            self.identity.keep_newest(cap);
            keep_newest(&mut self.decided, cap);
            keep_newest(&mut self.published, cap);
        }
        if self.cfg.follow_velocity_window > 0 {
            self.motion.observe(omni);
        }
        self.watch_identities(t_s, omni);
        if self.guard_cfg.reversal_prehistory {
            let confirmed: Vec<(u64, Point2)> = omni.tracks.iter().filter(|t| t.state == TrackState::Confirmed).map(|t| (t.id, t.velocity)).collect();
            self.guard.remember(&self.guard_cfg, &confirmed);
        }
        let sc = self.sched.config();
        if (sc.follow_nearest_first && sc.target_class.is_some()) || sc.classify_order == ClassifyOrder::Nearest {
            let from = self.pose.unwrap_or(self.cfg.home);
            let slews = omni
                .tracks
                .iter()
                .filter_map(|t| match self.lut.lookup(t.centroid) {
                    Lookup::Reachable { pan_deg, tilt_deg, .. } => Some((t.id, slew_deg(from, pan_deg, tilt_deg))),
                    Lookup::Unreachable => None,
                })
                .collect();
            self.sched.set_slew_deg(slews);
        }
        let before = self.job_seen;
        let ev = self.sched.on_omni(t_s, omni);
        self.push_schedule(ev);
        // A classify job that ended (or was preempted) finalises its votes.
        let job = self.sched.job();
        self.job_seen = job;
        if before != job {
            if let Job::Classify { track_id, .. } = before {
                self.finish_classify(track_id, t_s);
            }
            self.job_votes = 0;
            self.blob_gone = 0;
            self.unseen_in_view = 0;
            self.reaims = 0;
        }
    }

    fn push_schedule(&mut self, ev: Vec<ScheduleEvent>) {
        for e in ev {
            if let ScheduleEvent::Skipped { track_id, reason, .. } = e {
                self.skipped.push((track_id, reason));
                if self.skipped.len() > 16 {
                    self.skipped.remove(0);
                }
            }
            self.out.events.push(PtzEvent::Schedule(e));
        }
    }

    fn driver_failed(&mut self, t_s: f64, e: &DriverError) {
        let msg = e.to_string();
        self.last_error = Some(msg.clone());
        self.out.events.push(PtzEvent::DriverFailed { t_s, error: msg });
    }

    fn finish_classify(&mut self, track_id: u64, t_s: f64) {
        let Some(v) = self.votes.get(&track_id).copied() else { return };
        if self.decided.contains_key(&track_id) {
            return;
        }
        let omni = self.omni_verdicts.get(&track_id).copied();
        let hybrid = omni.and_then(|c| v.hybrid_class(&c, &self.cfg.hybrid_routing));
        self.decided.insert(track_id, omni.is_some());
        if omni.is_some() {
            self.published.insert(track_id, v);
        }
        self.out.events.push(PtzEvent::PtzClassified { track_id, t_s, ptz_only: v.ptz_only_class(), hybrid, votes: v });
    }

    /// Still frame of a classify job: matches the blobs to the tracks in view and classifies each
    /// matched blob that lies wholly inside the frame. A blob two tracks claim (objects merged
    /// in the view) is left alone: its box describes neither.
    fn classify_in_view(&mut self, frame: &BgrImage, omni: &OmniFrame, job_track: Option<u64>) -> Result<(), PtzLoopError> {
        let (w, h) = (frame.width as f64, frame.height as f64);
        let Some(pose) = self.pose else { return Ok(()) };
        let cands: Vec<(u64, Point2)> = omni
            .tracks
            .iter()
            .filter(|t| Some(t.id) == job_track || self.entered.contains(&t.id))
            .filter_map(|t| self.pixel_of_track(t, pose, w, h).map(|p| (t.id, p)))
            .collect();
        let fg_blobs: Vec<PtzBlob> = self.fg.blobs().to_vec();
        let blobs: Vec<Rect> = fg_blobs.iter().map(|b| b.bbox).collect();
        let claims = associate(&cands, &blobs, self.cfg.assoc_margin);
        let mut job_seen = None;
        let job_in_view = cands.iter().any(|(id, _)| Some(*id) == job_track);
        for (track_id, bi) in claims {
            let b = blobs[bi];
            self.last_seen.insert(track_id, self.frame);
            if Some(track_id) == job_track {
                job_seen = Some(b);
            }
            let e = self.cfg.edge_margin_px;
            let inside = b.x >= e && b.y >= e && b.right() <= w - e && b.bottom() <= h - e;
            if !inside {
                continue;
            }
            if let (Some(a), true) = (self.classify_blob(frame, fg_blobs[bi], track_id)?, Some(track_id) == job_track) {
                self.job_votes += 1;
                self.out.classified = Some((b, a));
            }
        }
        self.unseen_in_view = if job_in_view && job_seen.is_none() { self.unseen_in_view + 1 } else { 0 };
        self.last_blob = job_seen;
        if job_seen.is_some() {
            self.blob_gone = 0;
        } else {
            self.blob_gone += 1;
        }
        Ok(())
    }

    /// Queued tracks that got enough votes while the PTZ served another job and have left the
    /// view need no job of their own.
    fn finish_passing(&mut self, t_s: f64) {
        let job = self.sched.job().track_id();
        for id in self.sched.classify_queue() {
            let votes = self.votes.get(&id).map_or(0, |v| v.frames);
            let gone = self.last_seen.get(&id).is_some_and(|&f| self.frame - f >= self.cfg.blob_gone_frames as u64);
            if Some(id) != job && votes >= self.cfg.min_votes && gone {
                let ev = self.sched.classified_in_passing(id, t_s);
                self.push_schedule(ev);
                self.finish_classify(id, t_s);
            }
        }
    }

    /// Where `track`'s omni position appears in a PTZ frame taken at `pose`: its pan/tilt from
    /// the LUT, then the PTZ's pinhole model (image size, field of view at 1x, no roll).
    fn pixel_of_track(&self, track: &OmniTrack, pose: PtzPose, w: f64, h: f64) -> Option<Point2> {
        let Lookup::Reachable { pan_deg, tilt_deg, .. } = self.lut.lookup(track.centroid) else { return None };
        pixel_of_direction(pose, pan_deg, tilt_deg, w, h, self.cfg.hfov_1x_deg)
    }

    /// Classifies one blob for `track_id` and adds its votes.
    fn classify_blob(&mut self, frame: &BgrImage, blob: PtzBlob, track_id: u64) -> Result<Option<crate::classify::svm::PtzAnswer>, PtzLoopError> {
        let bbox = blob.bbox;
        let fill = blob.area_px / bbox.area().max(1.0);
        let speed_ratio = self.identity.ratio(track_id);
        let counted = !self.identity.doubted(track_id);
        if !counted {
            self.out.votes_cast.push(CastVote { track_id, bbox, speed_ratio, counted, decisions: None, fill });
            return Ok(None);
        }
        let hw = bbox.h / bbox.w.max(1e-9);
        let route = self.models.decider.route(hw);
        let (pm, pm_d) = self.models.pedestrian_motorcycle.predict(&self.ex.extract_bgr(PtzRoute::PedestrianMotorcycle, frame, bbox)?)?;
        let (cvan, cv_d) = self.models.car_van.predict(&self.ex.extract_bgr(PtzRoute::CarVan, frame, bbox)?)?;
        self.out.votes_cast.push(CastVote { track_id, bbox, speed_ratio, counted, decisions: Some([pm_d, cv_d]), fill });
        let ptz_only = if route == PtzRoute::CarVan { cvan } else { pm };
        let v = self.votes.entry(track_id).or_default();
        v.frames += 1;
        v.ptz_only[ptz_only.index()] += 1;
        v.ped_moto_svm[pm.index()] += 1;
        v.car_van_svm[cvan.index()] += 1;
        v.decider_car_van += (route == PtzRoute::CarVan) as u32;
        let hybrid_route = self.omni_verdicts.get(&track_id).map(|o| v.hybrid_route(o, &self.cfg.hybrid_routing));
        let hybrid = hybrid_route.map(|r| if r == PtzRoute::CarVan { cvan } else { pm });
        let answer = crate::classify::svm::PtzAnswer { hw, ptz_only_route: route, ptz_only, hybrid_route, hybrid };
        Ok(Some(answer))
    }

    /// One omni frame for the identity watch: every decided track's ground speed now.
    fn watch_identities(&mut self, t_s: f64, omni: &OmniFrame) {
        for t in &omni.tracks {
            let Some(v) = self.identity.watches(t.id).then(|| self.ground_speed(t)).flatten() else { continue };
            if let Some(speed_ratio) = self.identity.observe(t.id, v) {
                self.out.events.push(PtzEvent::VotesStopped { track_id: t.id, t_s, speed_ratio });
            }
        }
    }

    /// A track's ground speed (camera heights per second): its median centroid step (or the
    /// Kalman velocity) through the LUT ([`GroundTrack`]).
    fn ground_speed(&self, tr: &OmniTrack) -> Option<f64> {
        let velocity = self.motion.velocity(tr.id, VOTE_SPEED_MIN_STEPS).unwrap_or(tr.velocity);
        GroundTrack::of(self.lut, &OmniTrack { velocity, ..*tr }, self.cfg.fps).map(|g| g.vel[0].hypot(g.vel[1]))
    }

    /// Pose for an omni point (LUT) at a zoom, if reachable.
    fn pose_for(&self, p: Point2, zoom: f64) -> Option<PtzPose> {
        match self.lut.lookup(p) {
            Lookup::Reachable { pan_deg, tilt_deg, .. } => Some(PtzPose::new(pan_deg, tilt_deg, zoom.clamp(1.0, self.cfg.zoom_max))),
            Lookup::Unreachable => None,
        }
    }

    /// Where to aim for `track` moving `velocity` (omni px per frame; the follow job's smoothed one).
    /// - classify (`following == false`): the camera moves once from rest and holds, so the
    ///   delay-aware lead predicts to the measured command-to-settle time (+ a zoom change) plus
    ///   the job's `extra_s` (MOG2's warm-up while the object walks into view).
    /// - follow: the camera is re-commanded every few frames and mostly already moving with the
    ///   target, so it predicts to the measured response latency plus the travel time of the
    ///   remaining gap ([`DelayEstimator::follow_horizon_s`]); `extra_s` would put a followed
    ///   target ahead of the view's centre.
    fn aim_point(&self, track: &OmniTrack, velocity: Point2, zoom: f64, following: bool) -> Point2 {
        let from = self.pose.unwrap_or(self.cfg.home);
        let delay = &self.delay;
        let lead = match self.cfg.lead {
            LeadMode::Delay { .. } if following => LeadMode::Delay { extra_s: 0.0 },
            LeadMode::Delay { extra_s } => LeadMode::Delay { extra_s: extra_s + self.entry_time_s(track, zoom) },
            other => other,
        };
        lead.aim(track.centroid, velocity, track.theta_deg, self.cfg.fps, |p| {
            let d = match self.lut.lookup(p) {
                Lookup::Reachable { pan_deg, tilt_deg, .. } => slew_deg(from, pan_deg, tilt_deg),
                Lookup::Unreachable => 0.0,
            };
            if following {
                delay.follow_horizon_s(d)
            } else {
                delay.predict_s(d) + if (zoom - from.zoom).abs() > 0.05 { 0.1 } else { 0.0 }
            }
        })
    }

    /// How long after MOG2 is ready the object should still need to reach the view centre, so
    /// that it *enters* the still view after warm-up instead of standing in the first frame:
    /// MOG2 takes that frame as background, and an object already in it leaves a ghost and shows
    /// only its moving edges (blob fragments with the wrong H/W). Time for the object to move
    /// half the field of view plus half its own extent, at its angular speed from the LUT;
    /// warm-up included; capped by `classify_entry_max_s`.
    fn entry_time_s(&self, track: &OmniTrack, zoom: f64) -> f64 {
        let warmup_s = self.cfg.foreground.warmup_frames as f64 / self.cfg.fps;
        let dir = |p: Point2| match self.lut.lookup(p) {
            Lookup::Reachable { pan_deg, tilt_deg, .. } => Some((pan_deg, tilt_deg)),
            Lookup::Unreachable => None,
        };
        let angle = |a: (f64, f64), b: (f64, f64)| angle_diff_deg(a.0, b.0).hypot(a.1 - b.1);
        let (v, c) = (track.velocity, track.centroid);
        let speed = v.x.hypot(v.y);
        let horizon = 0.5 * self.cfg.fps; // omni frames
        let (Some(d0), Some(d1)) = (dir(c), dir(Point2::new(c.x + v.x * horizon, c.y + v.y * horizon))) else { return warmup_s };
        let omega = angle(d0, d1) / 0.5; // deg/s
        if !(omega > 1e-3 && speed > 1e-9) {
            return warmup_s;
        }
        // The object's half extent along its motion, from its omni box.
        let (ux, uy) = (v.x / speed, v.y / speed);
        let half = ux.abs() * track.bbox.w / 2.0 + uy.abs() * track.bbox.h / 2.0;
        let half_obj = match (dir(Point2::new(c.x - ux * half, c.y - uy * half)), dir(Point2::new(c.x + ux * half, c.y + uy * half))) {
            (Some(a), Some(b)) => angle(a, b) / 2.0,
            _ => 0.0,
        };
        let half_fov = self.cfg.hfov_1x_deg / 2.0 / zoom.max(1.0);
        warmup_s + ((half_fov + half_obj) / omega).min(self.cfg.classify_entry_max_s)
    }

    /// Ends a follow whose track has left its object ([`crate::ptz::follow_guard`]): a
    /// pedestrian track at vehicle speed (`follow_pedestrian_max_speed_m_s`, needs
    /// `mount_height_m`), or a track that turned round (`follow_reversal_*`).
    fn check_follow_identity(&mut self, t_s: f64, omni: &OmniFrame) {
        let Job::Follow { track_id, .. } = self.sched.job() else { return };
        if self.sched.awaiting_successor() {
            return;
        }
        let Some(tr) = omni.tracks.iter().find(|t| t.id == track_id) else { return };
        let pedestrian = self.sched.config().target_class == Some(ObjectClass::Pedestrian);
        let ground_speed = match (pedestrian, self.cfg.mount_height_m) {
            (true, Some(height_m)) => GroundTrack::of(self.lut, tr, self.cfg.fps).map(|g| g.vel[0].hypot(g.vel[1]) * height_m),
            _ => None,
        };
        if let Some(switched) = self.guard.observe(&self.guard_cfg, track_id, pedestrian, tr.velocity, ground_speed) {
            let ev = match switched {
                Switched::Reversed => self.sched.follow_target_turned(track_id, t_s, switched.reason()),
                Switched::TooFast => self.sched.drop_follow_target(track_id, t_s, switched.reason()),
            };
            self.push_schedule(ev);
        }
    }

    /// The follow job's steering (module docs): smoothed velocity, held zoom, a command every
    /// `follow_command_interval_s` to the lead's prediction; once the track's box reaches the
    /// omni image circle (`omni_circle`), every lead predicts from the last uncut ground track.
    /// `velocity`: known, instead of the track's recent steps (an estimate, not a track).
    fn steer_follow(&mut self, t_s: f64, job: Job, tr: &OmniTrack, velocity: Option<Point2>, driver: &mut dyn PtzDriver, size: (f64, f64)) {
        let law = self.follow_law_zoom(tr);
        let w = self.cfg.follow_velocity_window;
        let velocity = velocity.or_else(|| if w > 0 { self.motion.velocity(tr.id, w.div_ceil(2)) } else { None }).unwrap_or(tr.velocity);
        let mut aim = match self.follow.filter(|f| f.job == job) {
            Some(f) => f,
            None => {
                // A new target: start from the track's velocity and the zoom law (or, with
                // zoom off, the current zoom).
                FollowAim { job, velocity, zoom: self.follow_start_zoom(law), last_cmd_s: f64::NEG_INFINITY, uncut: None }
            }
        };
        // Leaving the omni view: neither the cut blob's motion nor its shrinking box is the object's.
        let cut = aim.uncut.is_some() && self.cut_by_omni_circle(tr);
        if !cut {
            aim.smooth(velocity, self.cfg.follow_velocity_smoothing);
            if self.cfg.follow_zoom {
                aim.zoom = hold_zoom(aim.zoom, law, self.cfg.follow_zoom_hysteresis);
            }
            aim.uncut = GroundTrack::of(self.lut, &OmniTrack { velocity: aim.velocity, ..*tr }, self.cfg.fps).map(|g| (t_s, g));
        }
        self.follow = Some(aim);
        if t_s - aim.last_cmd_s < self.cfg.follow_command_interval_s - 1e-6 {
            return;
        }
        let zoom = match (cut, self.cfg.follow_zoom) {
            (false, true) => self.acquire_zoom(tr, aim.zoom, size),
            _ => aim.zoom,
        };
        // The target on the ground now: as tracked, or, cut, reckoned.
        let ground = match aim.uncut {
            Some((t0, g)) if cut => Some(self.reckon_cut_track(tr, g, t_s - t0)),
            uncut => uncut.map(|(_, g)| g),
        };
        let on_ground = match (self.cfg.lead, ground) {
            (LeadMode::Delay { .. }, Some(g)) => Some(self.follow_lead_on_ground(g)),
            (LeadMode::Paper { beta_max }, Some(g)) if cut => Some(direction_of(g.at((1.0 + LeadMode::beta(beta_max, tr.theta_deg)) / self.cfg.fps))),
            (LeadMode::None, Some(g)) if cut => Some(direction_of(g.pos)),
            _ => None,
        }
        .map(|(pan, tilt)| PtzPose::new(pan, tilt, zoom.clamp(1.0, self.cfg.zoom_max)));
        let pose = on_ground.or_else(|| self.pose_for(self.aim_point(tr, aim.velocity, zoom, true), zoom));
        let Some(pose) = pose.or_else(|| self.pose_for(tr.centroid, zoom)) else { return };
        if self.command(t_s, pose, driver) {
            self.aimed_for = Some(job);
            self.went_home = false;
            if let Some(f) = self.follow.as_mut() {
                f.last_cmd_s = t_s;
            }
        }
    }

    /// Where a track cut by the omni image circle is `dt_s` after its last uncut ground track
    /// `g`: the circle cuts the blob across the radius, so the cut track's bearing from the
    /// camera holds and its range (the tilt) does not. The range is reckoned from `g`, the
    /// bearing taken from the track; the velocity is `g`'s.
    fn reckon_cut_track(&self, tr: &OmniTrack, g: GroundTrack, dt_s: f64) -> GroundTrack {
        let p = g.at(dt_s);
        let pos = match GroundTrack::of(self.lut, tr, self.cfg.fps) {
            Some(m) if m.pos[0].hypot(m.pos[1]) > 1e-9 => {
                let k = p[0].hypot(p[1]) / m.pos[0].hypot(m.pos[1]);
                [m.pos[0] * k, m.pos[1] * k]
            }
            _ => p,
        };
        GroundTrack { pos, ..g }
    }

    /// Whether `tr`'s box reaches the omni image circle (`omni_circle`): the box's extent from
    /// its centroid outwards along the radius, plus a pixel, lies beyond the circle.
    fn cut_by_omni_circle(&self, tr: &OmniTrack) -> bool {
        let Some((centre, radius)) = self.cfg.omni_circle else { return false };
        let (dx, dy) = (tr.centroid.x - centre.x, tr.centroid.y - centre.y);
        let r = dx.hypot(dy);
        if r < 1e-9 {
            return false;
        }
        let half_extent = ((dx / r).abs() * tr.bbox.w + (dy / r).abs() * tr.bbox.h) / 2.0;
        r + half_extent + 1.0 >= radius
    }

    /// The follow zoom law's zoom for `tr` (times `follow_zoom_factor`, within the camera's range).
    fn follow_law_zoom(&self, tr: &OmniTrack) -> f64 {
        (self.zoom_law.zoom(tr.bbox.area()) * self.cfg.follow_zoom_factor).clamp(1.0, self.cfg.zoom_max)
    }

    /// The zoom a follow starts with: the law's `law`, or with zoom off the current zoom (a
    /// standby waits at it, so the follow starts without a zoom change).
    fn follow_start_zoom(&self, law: f64) -> f64 {
        if self.cfg.follow_zoom {
            law
        } else {
            self.pose.map_or(1.0, |p| p.zoom)
        }
    }

    /// A standby job's pose: where its track should be when it leaves the region (its ground
    /// path, [`GroundTrack`], at the scheduler's exit time plus the camera's response latency,
    /// when the follow's first command takes effect), at the zoom the follow will start with.
    /// The camera moves there and holds; it moves again only when that point has drifted by more
    /// than a quarter of the view's half-width (the exit time is refined every omni frame).
    fn steer_standby(&mut self, t_s: f64, job: Job, tr: &OmniTrack, driver: &mut dyn PtzDriver, (w, h): (f64, f64)) {
        let Some(exit_s) = self.sched.standby_exit_s() else { return };
        let Some(g) = GroundTrack::of(self.lut, tr, self.cfg.fps) else { return };
        let (pan, tilt) = direction_of(g.at(exit_s + self.delay.follow_horizon_s(0.0)));
        let zoom = self.follow_start_zoom(self.follow_law_zoom(tr));
        let pose = PtzPose::new(pan, tilt, zoom);
        if self.aimed_for == Some(job) {
            let (half_h, _) = view_half_angles(self.cfg.hfov_1x_deg, zoom, w, h);
            let drift = self.target.map_or(f64::INFINITY, |t| pose_distance_deg(t, pose));
            if drift <= half_h / 4.0 || self.was_moving {
                return;
            }
        }
        if self.command(t_s, pose, driver) {
            self.aimed_for = Some(job);
            self.went_home = false;
        }
    }

    /// The delay-aware follow aim, predicted on the ground ([`GroundTrack`], with the follow's
    /// smoothed velocity) to now + [`DelayEstimator::follow_horizon_s`] of the slew, iterated to
    /// its fixed point like [`LeadMode::aim`]. A linear prediction in omni pixels — what the
    /// paper's one-frame lead can afford — is wrong over the second a long slew takes: near the
    /// omni camera a straight path is a curve in the fisheye image, and the aim ran up to 18°
    /// ahead of a walker, then fell back as the camera closed in, and the camera overshot.
    /// Returns (pan, tilt).
    fn follow_lead_on_ground(&self, g: GroundTrack) -> (f64, f64) {
        let from = self.pose.unwrap_or(self.cfg.home);
        let (mut pan, mut tilt) = direction_of(g.pos);
        for _ in 0..12 {
            let (p, t) = direction_of(g.at(self.delay.follow_horizon_s(slew_deg(from, pan, tilt))));
            let moved = angle_diff_deg(p, pan).abs().max((t - tilt).abs());
            (pan, tilt) = (p, t);
            if moved < 0.01 {
                break;
            }
        }
        (pan, tilt)
    }

    /// The follow zoom `wanted`, capped while the camera is still off its target
    /// (`follow_acquire_share`): the error is the angle from the camera's current direction to
    /// the target's (LUT), across the view (pan scaled by the cosine of the tilt) and along it.
    fn acquire_zoom(&self, tr: &OmniTrack, wanted: f64, (w, h): (f64, f64)) -> f64 {
        let (Some(share), Some(pose), Lookup::Reachable { pan_deg, tilt_deg, .. }) = (self.cfg.follow_acquire_share, self.pose, self.lut.lookup(tr.centroid)) else {
            return wanted;
        };
        let err_h = angle_diff_deg(pan_deg, pose.pan_deg) * pose.tilt_deg.to_radians().cos();
        let err_v = tilt_deg - pose.tilt_deg;
        let half_1x = view_half_angles(self.cfg.hfov_1x_deg, 1.0, w, h);
        wanted.min(zoom_to_hold(err_h, err_v, half_1x, share))
    }

    /// Whether a classify job can keep the current still view: the object's predicted ground path
    /// (LUT, [`GroundTrack`]) crosses it within the job's time limit, and the view is at most
    /// `classify_hold_zoom_ratio` wider than the job's own zoom. Then the camera does not move:
    /// MOG2 keeps the background it has learned (no restart, no object absorbed at a restart)
    /// and every object crossing that view is classified in passing.
    fn holds_view(&self, tr: &OmniTrack, zoom: f64, (w, h): (f64, f64)) -> bool {
        let (Some(ratio), Some(pose)) = (self.cfg.classify_hold_zoom_ratio, self.pose) else { return false };
        if self.was_moving || self.cmd.is_some() || zoom > ratio * pose.zoom {
            return false;
        }
        let Some(gt) = GroundTrack::of(self.lut, tr, self.cfg.fps) else { return false };
        let (mx, my) = ((1.0 - self.cfg.classify_hold_middle) * w / 2.0, (1.0 - self.cfg.classify_hold_middle) * h / 2.0);
        let steps = (self.sched.config().classify_max_s / 0.1) as usize;
        (0..=steps).any(|k| {
            let (pan, tilt) = crate::ptz::entry::direction_of(gt.at(k as f64 * 0.1));
            pixel_of_direction(pose, pan, tilt, w, h, self.cfg.hfov_1x_deg).is_some_and(|p| p.x > mx && p.x < w - mx && p.y > my && p.y < h - my)
        })
    }

    /// The zoom of a classify view: the zoom law times `classify_zoom_factor`, capped where the
    /// object's estimated height would fill more than `classify_fill` of the frame; at least 1.
    fn classify_zoom(&self, tr: &OmniTrack, (w, h): (f64, f64)) -> f64 {
        let law = self.zoom_law.zoom(tr.bbox.area()) * self.cfg.classify_zoom_factor;
        let height = GroundTrack::of(self.lut, tr, self.cfg.fps).map_or(0.0, |g| g.height_deg);
        let (_, half_v_1x) = view_half_angles(self.cfg.hfov_1x_deg, 1.0, w, h);
        law.min(zoom_to_fill(height, self.cfg.classify_fill, half_v_1x)).max(1.0)
    }

    /// The classify pose that lets the object enter the settled view ([`crate::ptz::entry`]).
    fn entry_pose(&self, tr: &OmniTrack, zoom: f64, margin_s: f64, (w, h): (f64, f64)) -> Option<PtzPose> {
        let at = GroundTrack::of(self.lut, tr, self.cfg.fps)?;
        let from = self.pose.unwrap_or(self.cfg.home);
        let zoom_s = if (zoom - from.zoom).abs() > 0.05 { 0.1 } else { 0.0 };
        let half = view_half_angles(self.cfg.hfov_1x_deg, zoom, w, h);
        let (pan, tilt, _) = entry_aim(&at, half, margin_s, self.cfg.classify_aim_on_path, |p, t| {
            self.delay.predict_s(slew_deg(from, p, t)) + zoom_s
        })?;
        Some(PtzPose::new(pan, tilt, zoom.clamp(1.0, self.cfg.zoom_max)))
    }

    fn command(&mut self, t_s: f64, pose: PtzPose, driver: &mut dyn PtzDriver) -> bool {
        match driver.move_absolute(pose) {
            Ok(()) => {
                // Only moves from rest measure the camera: a command that lands on a moving camera
                // replans a move already under way, and its duration says nothing clean.
                // A later command does not delay the first motion, so a pending response
                // measurement stays.
                let from = self.pose.filter(|_| !self.was_moving);
                self.cmd = from.map(|f| (t_s, f, pose));
                if let Some(f) = from {
                    self.response = Some((t_s, f));
                }
                self.target = Some(pose);
                true
            }
            Err(e) => {
                self.driver_failed(t_s, &e);
                false
            }
        }
    }

    fn steer(&mut self, t_s: f64, omni: &OmniFrame, driver: &mut dyn PtzDriver, (w, h): (f64, f64)) {
        let job = self.sched.job();
        // A follow waiting for a successor steers by no track (it is gone, or on another object):
        // the camera holds, or after a turn goes on where the walker should be.
        let track = job.track_id().filter(|_| !self.sched.awaiting_successor()).and_then(|id| omni.tracks.iter().find(|t| t.id == id));
        match (job, track) {
            (Job::Idle, _) if !self.went_home => {
                let home = self.cfg.home;
                self.went_home = self.command(t_s, home, driver);
                self.aimed_for = None;
            }
            (Job::Classify { .. }, Some(tr)) => {
                if self.aimed_for == Some(job) {
                    // Hold still — unless, on the first still frame, the object already stands in
                    // the view (the move took longer or the object came faster than predicted):
                    // MOG2 would take it as background, so aim ahead once more.
                    let settled = !self.was_moving && self.cmd.is_none();
                    if !settled || self.checked_view || self.reaims >= self.cfg.classify_max_reaims {
                        return;
                    }
                    self.checked_view = true;
                    let in_view = self.pose.and_then(|pose| self.pixel_of_track(tr, pose, w, h)).is_some();
                    if !in_view {
                        return;
                    }
                    self.reaims += 1;
                }
                let zoom = self.classify_zoom(tr, (w, h));
                if self.aimed_for != Some(job) && self.holds_view(tr, zoom, (w, h)) {
                    self.aimed_for = Some(job);
                    self.checked_view = true;
                    return;
                }
                let pose = match self.cfg.classify_entry_margin_s {
                    Some(margin) => self.entry_pose(tr, zoom, margin, (w, h)),
                    None => {
                        let p = self.aim_point(tr, tr.velocity, zoom, false);
                        self.pose_for(p, zoom)
                    }
                };
                if let Some(pose) = pose.or_else(|| self.pose_for(tr.centroid, zoom)) {
                    if self.command(t_s, pose, driver) {
                        self.aimed_for = Some(job);
                        self.went_home = false;
                        self.checked_view = false;
                    }
                }
            }
            (Job::Follow { .. }, Some(tr)) => self.steer_follow(t_s, job, tr, None, driver, (w, h)),
            (Job::Standby { .. }, Some(tr)) => self.steer_standby(t_s, job, tr, driver, (w, h)),
            (Job::Follow { .. }, None) => {
                if let Some(walker) = self.sched.turned_walker() {
                    self.steer_follow(t_s, job, &walker, Some(walker.velocity), driver, (w, h));
                }
            }
            _ => {}
        }
    }
}

/// Drops the oldest tracks (smallest ids: ids grow) of `map` beyond `cap`.
fn keep_newest<V>(map: &mut BTreeMap<u64, V>, cap: usize) {
    while map.len() > cap {
        map.pop_first();
    }
}

/// Pixel of the direction (`pan_deg`, `tilt_deg`) in a `w` x `h` frame taken at `pose` (the
/// inverse of [`crate::calib::pose_centring`]); `None` behind the camera or outside the frame.
pub fn pixel_of_direction(pose: PtzPose, pan_deg: f64, tilt_deg: f64, w: f64, h: f64, hfov_1x_deg: f64) -> Option<Point2> {
    let f = (w / 2.0) / (hfov_1x_deg.to_radians() / 2.0).tan() * pose.zoom;
    let dir = |p: f64, t: f64| [t.cos() * p.cos(), -t.cos() * p.sin(), t.sin()];
    let (p, t) = (pose.pan_deg.to_radians(), pose.tilt_deg.to_radians());
    let fwd = dir(p, t);
    let right = [-p.sin(), -p.cos(), 0.0];
    let down = [fwd[1] * right[2] - fwd[2] * right[1], fwd[2] * right[0] - fwd[0] * right[2], fwd[0] * right[1] - fwd[1] * right[0]];
    let d = dir(pan_deg.to_radians(), tilt_deg.to_radians());
    let dot = |a: [f64; 3]| a[0] * d[0] + a[1] * d[1] + a[2] * d[2];
    let z = dot(fwd);
    if z <= 1e-6 {
        return None;
    }
    let px = Point2::new(w / 2.0 + f * dot(right) / z, h / 2.0 + f * dot(down) / z);
    (px.x >= 0.0 && px.y >= 0.0 && px.x < w && px.y < h).then_some(px)
}

/// Which blob each track claims: the blob whose box, grown by `margin` of its size, contains the
/// track's point and whose centre is nearest (in box sizes). Blobs claimed by two or more tracks
/// are dropped. Returns (track, blob index) pairs.
pub fn associate(tracks: &[(u64, Point2)], blobs: &[Rect], margin: f64) -> Vec<(u64, usize)> {
    let mut claims: Vec<(u64, usize)> = Vec::new();
    for &(id, p) in tracks {
        let best = blobs
            .iter()
            .enumerate()
            .filter(|(_, b)| {
                let (mx, my) = (margin * b.w, margin * b.h);
                p.x >= b.x - mx && p.x <= b.right() + mx && p.y >= b.y - my && p.y <= b.bottom() + my
            })
            .map(|(i, b)| {
                let c = b.center();
                (i, ((p.x - c.x) / b.w.max(1.0)).hypot((p.y - c.y) / b.h.max(1.0)))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((i, _)) = best {
            claims.push((id, i));
        }
    }
    let claimed_once = |i: usize| claims.iter().filter(|c| c.1 == i).count() == 1;
    claims.iter().copied().filter(|c| claimed_once(c.1)).collect()
}

#[cfg(test)]
mod vote_tests {
    use super::*;

    #[test]
    fn a_tied_hybrid_vote_goes_to_the_omni_class_and_a_clear_one_to_the_svm() {
        let v = |car_van: [u32; 4], ped_moto: [u32; 4]| PtzVotes { frames: 6, car_van_svm: car_van, ped_moto_svm: ped_moto, ..Default::default() };
        let (van, car, moto, ped) = (ObjectClass::Van, ObjectClass::Car, ObjectClass::Motorcycle, ObjectClass::Pedestrian);
        assert_eq!((van.index(), car.index(), moto.index(), ped.index()), (0, 1, 2, 3));
        // An omni class on 9 votes of its own class (well above `min_omni_votes`).
        let sure = |c: ObjectClass| {
            let mut votes = [0; 4];
            votes[c.index()] = 9;
            OmniVerdict { class: c, votes }
        };
        let r = HybridRouting::default();
        let tied = v([3, 3, 0, 0], [0, 0, 3, 3]);
        for c in [car, van, ped, moto] {
            assert_eq!(tied.hybrid_class(&sure(c), &r), Some(c));
        }
        let clear = v([12, 1, 0, 0], [0, 0, 1, 12]);
        assert_eq!(clear.hybrid_class(&sure(car), &r), Some(van));
        assert_eq!(clear.hybrid_class(&sure(moto), &r), Some(ped));
        // A close SVM tally against a sure omni class: the omni votes weigh more.
        let close = v([4, 2, 0, 0], [0, 0, 1, 5]);
        assert_eq!(close.hybrid_class(&sure(car), &r), Some(car));
        assert_eq!(close.hybrid_class(&sure(car), &HybridRouting::PLAIN), Some(van), "the paper: the SVM alone");
        assert_eq!(v([0; 4], [0; 4]).hybrid_class(&sure(car), &r), None);
        // A "motorcycle" whose omni votes were mostly car/van goes to the car/van SVM; its
        // ties go to the group's most-voted omni class (car).
        let mixed = OmniVerdict { class: moto, votes: [7, 8, 8, 0] };
        assert_eq!(tied.hybrid_route(&mixed, &r), PtzRoute::CarVan);
        assert_eq!(tied.hybrid_class(&mixed, &r), Some(car));
        assert_eq!(tied.hybrid_class(&mixed, &HybridRouting::PLAIN), Some(moto));
        // A "motorcycle" on one omni vote: the decider's majority (car/van on 5 of 6) decides.
        let thin = OmniVerdict { class: moto, votes: [0, 0, 1, 0] };
        let seen_wide = PtzVotes { decider_car_van: 5, ..clear };
        assert_eq!(seen_wide.hybrid_class(&thin, &r), Some(van));
        assert_eq!(clear.hybrid_class(&thin, &r), Some(ped), "the decider said pedestrian/motorcycle");
    }
}

#[cfg(test)]
mod assoc_tests {
    use super::*;

    #[test]
    fn pixel_of_direction_inverts_the_installers_centring() {
        let pose = PtzPose::new(-30.0, -20.0, 3.0);
        for px in [Point2::new(100.0, 700.0), Point2::new(900.5, 20.0), Point2::new(512.0, 384.0)] {
            let (pan, tilt) = crate::calib::pose_centring(pose, px, 1024, 768, 55.0);
            let back = pixel_of_direction(pose, pan, tilt, 1024.0, 768.0, 55.0).unwrap();
            assert!((back.x - px.x).abs() < 1e-6 && (back.y - px.y).abs() < 1e-6, "{px:?} → {back:?}");
        }
        // Behind the camera or outside the frame: none.
        assert!(pixel_of_direction(pose, 150.0, -20.0, 1024.0, 768.0, 55.0).is_none());
        assert!(pixel_of_direction(pose, -10.0, -20.0, 1024.0, 768.0, 55.0).is_none());
    }

    #[test]
    fn association_takes_the_nearest_blob_and_drops_shared_ones() {
        let blobs = [Rect::new(100.0, 100.0, 50.0, 100.0), Rect::new(400.0, 100.0, 50.0, 100.0)];
        // Track 1 inside blob 0, track 2 just beside blob 1 (within the margin), track 3 far away.
        let t = [(1, Point2::new(120.0, 150.0)), (2, Point2::new(460.0, 150.0)), (3, Point2::new(800.0, 600.0))];
        assert_eq!(associate(&t, &blobs, 0.5), vec![(1, 0), (2, 1)]);
        assert_eq!(associate(&t, &blobs, 0.0), vec![(1, 0)]);
        // Two tracks in one blob (merged objects): neither gets it.
        let t = [(1, Point2::new(110.0, 150.0)), (2, Point2::new(140.0, 150.0))];
        assert!(associate(&t, &blobs, 0.5).is_empty());
    }
}

/// A first motion larger than this (degrees) ends the response-latency measurement (real
/// cameras report their position with some jitter).
const RESPONSE_MOTION_DEG: f64 = 0.05;
/// Centroid steps a track needs before its median step is its speed.
const VOTE_SPEED_MIN_STEPS: usize = 6;

/// Pan/tilt distance between two poses: the slower axis's travel, degrees.
fn pose_distance_deg(a: PtzPose, b: PtzPose) -> f64 {
    slew_deg(b, a.pan_deg, a.tilt_deg)
}

/// The slew from `from` to the direction (`pan_deg`, `tilt_deg`): the slower axis's travel,
/// degrees (what the move's settle time depends on).
fn slew_deg(from: PtzPose, pan_deg: f64, tilt_deg: f64) -> f64 {
    angle_diff_deg(pan_deg, from.pan_deg).abs().max((tilt_deg - from.tilt_deg).abs())
}

/// A follow job's aim state: the track velocity's running mean (the Kalman velocity of a walking
/// blob jitters by tens of percent frame to frame, and the lead multiplies it by several frames),
/// the zoom held, and when it last commanded.
#[derive(Debug, Clone, Copy, PartialEq)]
struct FollowAim {
    job: Job,
    velocity: Point2,
    zoom: f64,
    last_cmd_s: f64,
    /// The target's ground track when its box last lay inside the omni image circle, and when
    /// (`omni_circle`).
    uncut: Option<(f64, GroundTrack)>,
}

impl FollowAim {
    fn smooth(&mut self, v: Point2, weight: f64) {
        if v.x.is_finite() && v.y.is_finite() {
            self.velocity = Point2::new(self.velocity.x + weight * (v.x - self.velocity.x), self.velocity.y + weight * (v.y - self.velocity.y));
        }
    }
}

/// The zoom to command: `held` unless the law's `wanted` differs from it by more than the
/// fraction `hysteresis`.
fn hold_zoom(held: f64, wanted: f64, hysteresis: f64) -> f64 {
    if (wanted / held).ln().abs() > (1.0 + hysteresis).ln() {
        wanted
    } else {
        held
    }
}

#[cfg(test)]
mod follow_tests {
    use super::*;
    use crate::clock::SimClock;
    use crate::driver::sim::{PtzDynamics, SimPtzDriver};
    use crate::driver::PtzLimits;
    use crate::mapping::lut::{GridSample, GridSpec};
    use crate::ptz::scheduler::JobKind;
    use crate::track::tracker::TrackState;
    use std::path::Path;

    /// A 528x480 omni image whose LUT is linear: pan = 0.4·(x − 264)°, tilt = −30 − 0.1·(y − 240)°.
    fn linear_lut() -> Lut {
        let spec = GridSpec { omni_width: 528, omni_height: 480, grid_step_px: 24.0 };
        let mut samples = Vec::new();
        for j in 0..spec.rows() {
            for i in 0..spec.cols() {
                let p = spec.point(i, j);
                samples.push(GridSample { u_px: p.x, v_px: p.y, pose: Some(lut_pose(p)) });
            }
        }
        Lut::build(spec, &samples, "test").unwrap()
    }
    fn lut_pose(p: Point2) -> (f64, f64) {
        (0.4 * (p.x - 264.0), -30.0 - 0.1 * (p.y - 240.0))
    }

    /// Records every pose the loop commands.
    struct Recording(SimPtzDriver, Vec<PtzPose>);
    impl PtzDriver for Recording {
        fn name(&self) -> &str {
            self.0.name()
        }
        fn limits(&self) -> PtzLimits {
            self.0.limits()
        }
        fn move_absolute(&mut self, target: PtzPose) -> Result<(), DriverError> {
            self.1.push(target);
            self.0.move_absolute(target)
        }
        fn stop(&mut self) -> Result<(), DriverError> {
            self.0.stop()
        }
        fn status(&mut self) -> Result<PtzStatus, DriverError> {
            self.0.status()
        }
        fn home(&mut self) -> Result<(), DriverError> {
            self.0.home()
        }
    }

    struct Run {
        /// Mean |pan error| (camera vs the target's true LUT pan) over the last 1.5 s, degrees.
        steady_err_deg: f64,
        follow_frames: u32,
        commands: u32,
        response_latency_s: f64,
        responses: usize,
    }

    /// A pedestrian-like track crossing at 1 px/frame (10 °/s of pan) with jittery Kalman
    /// velocities; the camera starts at home, having calibrated on one move from rest first.
    fn follow_run(lead: LeadMode) -> Run {
        let models = PtzClassifier::load_dir(&Path::new(env!("CARGO_MANIFEST_DIR")).join("training/models")).unwrap();
        let lut = linear_lut();
        let home = PtzPose::new(0.0, -30.0, 1.0);
        let mut cfg = PtzLoopConfig { lead, home, follow_zoom: false, ..Default::default() };
        cfg.scheduler.target_class = Some(ObjectClass::Pedestrian);
        let dynamics = PtzDynamics::default();
        let clock = SimClock::new(0.0);
        let mut driver = Recording(SimPtzDriver::builder(clock.clone()).dynamics(dynamics).home(home).build().unwrap(), Vec::new());
        let mut ptz = PtzPipeline::new(cfg, &lut, &models).unwrap();
        let frame = BgrImage::new(64, 48);
        let fps = 25.0;
        let (x0, y0, v) = (150.0, 240.0, Point2::new(1.0, 0.0));
        let (mut errs, mut follow_frames, mut commands_following) = (Vec::new(), 0, 0);
        for k in 0..150u64 {
            let t = k as f64 / fps;
            clock.set(t);
            // The object appears after 1 s (the loop first sends the camera home: one move from rest).
            let mut omni = OmniFrame { frame: k, tracks: Vec::new(), events: Vec::new() };
            let c = Point2::new(x0 + v.x * k as f64, y0);
            if k >= 25 {
                let jitter = if k % 2 == 0 { 0.3 } else { -0.3 };
                omni.tracks.push(OmniTrack {
                    id: 7,
                    state: TrackState::Confirmed,
                    bbox: Rect::new(c.x - 4.0, c.y - 8.0, 8.0, 16.0),
                    centroid: c,
                    velocity: Point2::new(v.x + jitter, v.y),
                    theta_deg: 0.0,
                    in_region: false,
                    frame_class: None,
                    class: Some(ObjectClass::Pedestrian),
                    votes: [0; 4],
                    exit_frames: None,
                    blob: None,
                });
                if k == 25 {
                    omni.events.push(OmniEvent::Classified { track_id: 7, frame: k, class: Some(ObjectClass::Pedestrian), votes: [0, 0, 0, 9] });
                }
            }
            let status = driver.status();
            let before = driver.1.len();
            ptz.process(t, &omni, &frame, status, &mut driver).unwrap();
            if let Job::Follow { .. } = ptz.scheduler().job() {
                follow_frames += 1;
                commands_following += (driver.1.len() - before) as u32;
                if k >= 150 - 38 {
                    let pose = driver.status().unwrap().pose;
                    errs.push((pose.pan_deg - lut_pose(c).0).abs());
                }
            }
        }
        Run {
            steady_err_deg: errs.iter().sum::<f64>() / errs.len() as f64,
            follow_frames,
            commands: commands_following,
            response_latency_s: ptz.delay_model().response_latency_s(),
            responses: ptz.delay_model().responses_seen(),
        }
    }

    /// A walker whose region votes name the target crosses the region at 1 px/frame and leaves
    /// it (its class decided) at frame 100, 54° of pan from home; returns the camera's pan error
    /// to the walker on the follow's first frame and the commands sent while it stood by.
    fn standby_run(standby_s: f64) -> (f64, usize) {
        let models = PtzClassifier::load_dir(&Path::new(env!("CARGO_MANIFEST_DIR")).join("training/models")).unwrap();
        let lut = linear_lut();
        let home = PtzPose::new(0.0, -30.0, 1.0);
        let mut cfg = PtzLoopConfig { home, follow_zoom: false, ..Default::default() };
        cfg.scheduler.target_class = Some(ObjectClass::Pedestrian);
        cfg.scheduler.follow_standby_s = standby_s;
        let clock = SimClock::new(0.0);
        let mut driver = Recording(SimPtzDriver::builder(clock.clone()).dynamics(PtzDynamics::default()).home(home).build().unwrap(), Vec::new());
        let mut ptz = PtzPipeline::new(cfg, &lut, &models).unwrap();
        let frame = BgrImage::new(64, 48);
        let (mut standby_commands, mut first_follow_err) = (0, None);
        for k in 0..110u64 {
            let t = k as f64 / 25.0;
            clock.set(t);
            let c = Point2::new(300.0 + k as f64, 240.0);
            let decided = k >= 100;
            let mut votes = [0; 4];
            votes[ObjectClass::Pedestrian.index()] = (k as u32 / 4).min(12);
            let track = OmniTrack {
                bbox: Rect::new(c.x - 4.0, c.y - 8.0, 8.0, 16.0),
                centroid: c,
                velocity: Point2::new(1.0, 0.0),
                in_region: !decided,
                class: decided.then_some(ObjectClass::Pedestrian),
                votes,
                exit_frames: (!decided).then(|| (100 - k) as f64),
                ..crate::ptz::scheduler::tests::track(7)
            };
            let events = if k == 100 { vec![OmniEvent::Classified { track_id: 7, frame: k, class: Some(ObjectClass::Pedestrian), votes }] } else { Vec::new() };
            let omni = OmniFrame { frame: k, tracks: vec![track], events };
            let status = driver.status();
            let before = driver.1.len();
            ptz.process(t, &omni, &frame, status, &mut driver).unwrap();
            match ptz.scheduler().job() {
                Job::Standby { .. } => standby_commands += driver.1.len() - before,
                Job::Follow { .. } if first_follow_err.is_none() => first_follow_err = Some((driver.status().unwrap().pose.pan_deg - lut_pose(c).0).abs()),
                _ => {}
            }
        }
        (first_follow_err.unwrap(), standby_commands)
    }

    #[test]
    fn a_standby_puts_the_camera_where_the_follow_begins() {
        let (err_off, commands_off) = standby_run(0.0);
        let (err_on, commands_on) = standby_run(1.5);
        assert!(err_off > 50.0, "from home: {err_off}");
        assert_eq!(commands_off, 0);
        assert!(err_on < 2.0, "waiting where the walker leaves the region: {err_on}");
        assert!((1..=3).contains(&commands_on), "it holds still, re-aiming at most when the exit point drifts: {commands_on}");
    }

    /// The shipped models, the linear LUT and a simulated PTZ at home on a blank frame.
    struct Rig {
        models: PtzClassifier,
        lut: Lut,
        home: PtzPose,
        clock: SimClock,
        driver: SimPtzDriver,
        frame: BgrImage,
    }
    fn rig() -> Rig {
        let home = PtzPose::new(0.0, -30.0, 1.0);
        let clock = SimClock::new(0.0);
        Rig {
            models: PtzClassifier::load_dir(&Path::new(env!("CARGO_MANIFEST_DIR")).join("training/models")).unwrap(),
            lut: linear_lut(),
            home,
            driver: SimPtzDriver::builder(clock.clone()).home(home).build().unwrap(),
            clock,
            frame: BgrImage::new(64, 48),
        }
    }

    #[test]
    fn a_decided_track_that_slows_to_a_walk_stops_voting() {
        let Rig { models, lut, home, clock, mut driver, frame } = rig();
        let run = |ratio: Option<f64>, driver: &mut SimPtzDriver| {
            let cfg = PtzLoopConfig { home, vote_speed_ratio: ratio, ..Default::default() };
            let mut ptz = PtzPipeline::new(cfg, &lut, &models).unwrap();
            let (mut x, mut stopped, mut counted) = (100.0, Vec::new(), Vec::new());
            // A motorcycle's track, decided at frame 20 at 6 px/frame, goes on at a walker's
            // 0.6 px/frame from frame 40; one blob is classified for it every frame.
            for k in 0..80u64 {
                let v = if k < 40 { 6.0 } else { 0.6 };
                x += v;
                let track = OmniTrack { centroid: Point2::new(x, 240.0), bbox: Rect::new(x - 5.0, 235.0, 10.0, 10.0), velocity: Point2::new(v, 0.0), ..crate::ptz::scheduler::tests::track(7) };
                let events = if k == 20 { vec![OmniEvent::Classified { track_id: 7, frame: k, class: Some(ObjectClass::Motorcycle), votes: [0, 0, 9, 0] }] } else { Vec::new() };
                let omni = OmniFrame { frame: k, tracks: vec![track], events };
                clock.set(k as f64 / 25.0);
                let status = driver.status();
                let out = ptz.process(k as f64 / 25.0, &omni, &frame, status, driver).unwrap();
                stopped.extend(out.events.iter().filter_map(|e| match e {
                    PtzEvent::VotesStopped { track_id: 7, speed_ratio, .. } => Some((k, *speed_ratio)),
                    _ => None,
                }));
                ptz.classify_blob(&frame, PtzBlob { bbox: Rect::new(10.0, 10.0, 30.0, 20.0), area_px: 600.0 }, 7).unwrap();
                counted.push(ptz.out.votes_cast.last().is_some_and(|c| c.counted));
            }
            (stopped, counted, ptz.votes()[&7].frames)
        };
        let (stopped, counted, frames) = run(Some(5.0), &mut driver);
        let [(k, q)] = stopped[..] else { panic!("one event: {stopped:?}") };
        // The median of 12 steps turns at frame 46, then five frames out of range.
        assert!((46..=54).contains(&k), "stopped at frame {k}");
        assert!((q - 0.1).abs() < 0.02, "speed ratio {q}");
        assert!(counted[..k as usize].iter().all(|&c| c) && counted[k as usize..].iter().all(|&c| !c));
        assert_eq!(frames, k as u32);
        let (stopped, counted, frames) = run(None, &mut driver);
        assert!(stopped.is_empty() && counted.iter().all(|&c| c) && frames == 80, "off: every vote counts");
        assert!(PtzLoopConfig { vote_speed_ratio: Some(1.0), ..Default::default() }.validate().is_err());
    }

    #[test]
    fn a_long_run_keeps_the_votes_of_the_newest_tracks_only() {
        let Rig { models, lut, home, clock, mut driver, frame } = rig();
        let run = |retention: Option<usize>, driver: &mut SimPtzDriver| {
            let cfg = PtzLoopConfig { home, vote_retention: retention, ..Default::default() };
            let mut ptz = PtzPipeline::new(cfg, &lut, &models).unwrap();
            // 50 objects classified by the omni loop, one a frame, each with a PTZ vote.
            for k in 0..50u64 {
                let id = k + 1;
                ptz.votes.insert(id, PtzVotes { frames: 1, ..Default::default() });
                let class = Some(ObjectClass::Car);
                let omni = OmniFrame { frame: k, tracks: Vec::new(), events: vec![OmniEvent::Classified { track_id: id, frame: k, class, votes: [0, 9, 0, 0] }] };
                clock.set(k as f64 / 25.0);
                let status = driver.status();
                ptz.process(k as f64 / 25.0, &omni, &frame, status, driver).unwrap();
            }
            ptz
        };
        let kept = run(Some(8), &mut driver);
        assert_eq!(kept.votes().keys().copied().collect::<Vec<_>>(), (43..=50).collect::<Vec<u64>>());
        assert_eq!((kept.omni_verdicts.len(), kept.decided.len()), (8, 8));
        let all = run(None, &mut driver);
        assert_eq!((all.votes().len(), all.omni_verdicts.len()), (50, 50));
        assert!(PtzLoopConfig { vote_retention: Some(0), ..Default::default() }.validate().is_err());
    }

    #[test]
    fn follow_commands_steadily_and_the_delay_lead_keeps_the_target_centred() {
        let delay = follow_run(LeadMode::Delay { extra_s: 0.5 });
        let none = follow_run(LeadMode::None);
        let paper = follow_run(LeadMode::Paper { beta_max: 2.0 });
        assert_eq!(delay.follow_frames, 125);
        // A command every 0.08 s = every other frame, whether or not the camera settled.
        assert!((62..=64).contains(&delay.commands), "{} commands", delay.commands);
        // The response latency was measured from the driver (0.15 s in the default dynamics, to
        // within a frame), not taken from the 0.3 s prior.
        assert!(delay.responses >= 1 && (delay.response_latency_s - 0.15).abs() < 0.04, "{}", delay.response_latency_s);
        // No lead lags by about latency × speed (0.15 s × 10 °/s); the delay lead does not.
        assert!(none.steady_err_deg > 1.0, "none {}", none.steady_err_deg);
        assert!(delay.steady_err_deg < 0.4, "delay {}", delay.steady_err_deg);
        assert!(delay.steady_err_deg < paper.steady_err_deg && paper.steady_err_deg < none.steady_err_deg, "delay {} paper {} none {}", delay.steady_err_deg, paper.steady_err_deg, none.steady_err_deg);
    }

    /// Follows a pedestrian track for 100 frames on the linear LUT with the PTZ 5 m up, moving
    /// `vx(k)` px/frame in frame k (1 px/frame is 1.5 m/s on the ground). Returns the frames
    /// followed and the reasons the follow jobs finished.
    fn follow_track(vx: impl Fn(u64) -> f64) -> (u32, Vec<&'static str>) {
        let models = PtzClassifier::load_dir(&Path::new(env!("CARGO_MANIFEST_DIR")).join("training/models")).unwrap();
        let lut = linear_lut();
        let home = PtzPose::new(0.0, -30.0, 1.0);
        let mut cfg = PtzLoopConfig { home, follow_zoom: false, mount_height_m: Some(5.0), ..Default::default() };
        cfg.scheduler.target_class = Some(ObjectClass::Pedestrian);
        // The checks alone: no waiting for a new track on the object (the scheduler's tests).
        cfg.scheduler.follow_handover_s = 0.0;
        let clock = SimClock::new(0.0);
        let mut driver = SimPtzDriver::builder(clock.clone()).home(home).build().unwrap();
        let mut ptz = PtzPipeline::new(cfg, &lut, &models).unwrap();
        let frame = BgrImage::new(64, 48);
        let (mut x, mut followed, mut finished) = (100.0, 0, Vec::new());
        for k in 0..100u64 {
            let t = k as f64 / 25.0;
            clock.set(t);
            let v = vx(k);
            x += v;
            let c = Point2::new(x, 240.0);
            let track = OmniTrack { bbox: Rect::new(c.x - 4.0, c.y - 8.0, 8.0, 16.0), centroid: c, velocity: Point2::new(v, 0.0), ..crate::ptz::scheduler::tests::track(7) };
            let events = if k == 0 { vec![OmniEvent::Classified { track_id: 7, frame: k, class: Some(ObjectClass::Pedestrian), votes: [0, 0, 0, 9] }] } else { Vec::new() };
            let omni = OmniFrame { frame: k, tracks: vec![track], events };
            let status = driver.status();
            let out = ptz.process(t, &omni, &frame, status, &mut driver).unwrap();
            for e in &out.events {
                if let PtzEvent::Schedule(ScheduleEvent::Finished { kind: JobKind::Follow, reason, .. }) = e {
                    finished.push(*reason);
                }
            }
            followed += matches!(ptz.scheduler().job(), Job::Follow { track_id: 7, .. }) as u32;
        }
        (followed, finished)
    }

    /// A car followed at 2 px/frame straight out from the centre of an omni image circle of
    /// radius 160 (along +y: the test LUT's tilt); from where its 24 px tall box reaches the
    /// circle (y = 388) the blob is cut: the box shrinks from the outside and its centroid
    /// creeps on at a quarter of the car's speed. Returns the last commanded tilt and zoom, and
    /// the car's LUT tilt then.
    fn follow_to_the_circle(circle: Option<(Point2, f64)>) -> (f64, f64, f64) {
        let Rig { models, lut, home, clock, mut driver, frame } = rig();
        let mut cfg = PtzLoopConfig { home, omni_circle: circle, ..Default::default() };
        cfg.scheduler.target_class = Some(ObjectClass::Car);
        let mut ptz = PtzPipeline::new(cfg, &lut, &models).unwrap();
        let (mut last, mut car_y) = (None, 0.0);
        for k in 0..70u64 {
            let t = k as f64 / 25.0;
            clock.set(t);
            car_y = 300.0 + 2.0 * k as f64;
            let h_box = 24.0;
            let bottom = (car_y + h_box / 2.0).min(400.0);
            let top = (car_y - h_box / 2.0).min(bottom - 2.0);
            let c = Point2::new(264.0, 0.5 * (top + bottom));
            let velocity = Point2::new(0.0, if car_y + h_box / 2.0 > 400.0 { 0.5 } else { 2.0 });
            let track = OmniTrack { bbox: Rect::new(244.0, top, 40.0, bottom - top), centroid: c, velocity, ..crate::ptz::scheduler::tests::track(7) };
            let events = if k == 0 { vec![OmniEvent::Classified { track_id: 7, frame: k, class: Some(ObjectClass::Car), votes: [0, 9, 0, 0] }] } else { Vec::new() };
            let omni = OmniFrame { frame: k, tracks: vec![track], events };
            let status = driver.status();
            ptz.process(t, &omni, &frame, status, &mut driver).unwrap();
            last = ptz.state().target.or(last);
        }
        let p = last.unwrap();
        (p.tilt_deg, p.zoom, lut_pose(Point2::new(264.0, car_y)).1)
    }

    #[test]
    fn a_car_leaving_the_omni_view_is_followed_by_its_last_uncut_motion() {
        let circle = Some((Point2::new(264.0, 240.0), 160.0));
        let (tilt_cut, zoom_cut, car_tilt) = follow_to_the_circle(None);
        let (tilt, zoom, _) = follow_to_the_circle(circle);
        // The car ends at y = 438 (tilt -49.8°); its cut box stopped at 400 (-46°), and shrank
        // to 2 px, for which the zoom law asks 10x.
        assert!((car_tilt + 49.8).abs() < 0.1, "{car_tilt}");
        // (The command leads the car by the lead's horizon, about 1° at its 5 °/s.)
        assert!((tilt - car_tilt).abs() < 2.0, "dead reckoning keeps the camera on the car: tilt {tilt} against {car_tilt}");
        assert!(tilt_cut - car_tilt > 3.0, "the cut track alone leaves it behind: tilt {tilt_cut}");
        assert!(zoom_cut > 5.0 && zoom < 2.0, "the zoom is held, not raised for the shrinking box: {zoom} against {zoom_cut}");
    }

    #[test]
    fn a_pedestrian_track_at_car_speed_is_no_longer_followed() {
        let (walked, ended) = follow_track(|_| 1.0);
        assert_eq!((walked, ended.len()), (100, 0), "a walker is followed throughout: {ended:?}");
        // From frame 40 at 10 px/frame (15 m/s): the omni track took a passing car.
        let (followed, ended) = follow_track(|k| if k >= 40 { 10.0 } else { 1.0 });
        // The (upper) median of the last 16 frames passes 7 m/s once 8 of them are fast: on
        // the 8th fast frame, k = 47.
        assert_eq!(followed, 47);
        assert_eq!(ended, ["the track moves faster than a pedestrian: it switched to another object"]);
    }

    #[test]
    fn a_track_that_turns_round_is_no_longer_followed() {
        // From frame 60 the track goes back at the same speed: it took a walker coming the
        // other way. The recent 12-frame mean slows through zero as it turns and passes the
        // 0.3 px/frame floor, pointing back, once 8 of its frames do (x = −1/3): k = 67.
        let (followed, ended) = follow_track(|k| if k >= 60 { -1.0 } else { 1.0 });
        assert_eq!(followed, 67);
        assert_eq!(ended, ["the track turned round: it switched to an object coming the other way"]);
        // A walker who slows to a stop is followed throughout.
        let (followed, ended) = follow_track(|k| (1.0 - k as f64 / 60.0).max(0.0));
        assert_eq!((followed, ended.len()), (100, 0), "{ended:?}");
    }

    /// The zooms commanded while following, with zoom on, a target that stands 46° of pan from
    /// the camera at the start.
    fn follow_zooms(acquire_share: Option<f64>) -> Vec<f64> {
        let models = PtzClassifier::load_dir(&Path::new(env!("CARGO_MANIFEST_DIR")).join("training/models")).unwrap();
        let lut = linear_lut();
        let home = PtzPose::new(0.0, -30.0, 1.0);
        let mut cfg = PtzLoopConfig { home, follow_acquire_share: acquire_share, ..Default::default() };
        cfg.scheduler.target_class = Some(ObjectClass::Pedestrian);
        let clock = SimClock::new(0.0);
        let mut driver = Recording(SimPtzDriver::builder(clock.clone()).home(home).build().unwrap(), Vec::new());
        let mut ptz = PtzPipeline::new(cfg, &lut, &models).unwrap();
        let frame = BgrImage::new(64, 48);
        for k in 0..75u64 {
            let t = k as f64 / 25.0;
            clock.set(t);
            let c = Point2::new(150.0 + 0.5 * k as f64, 240.0);
            let track = OmniTrack { bbox: Rect::new(c.x - 2.0, c.y - 4.0, 4.0, 8.0), centroid: c, velocity: Point2::new(0.5, 0.0), ..crate::ptz::scheduler::tests::track(7) };
            let events = if k == 0 { vec![OmniEvent::Classified { track_id: 7, frame: k, class: Some(ObjectClass::Pedestrian), votes: [0, 0, 0, 9] }] } else { Vec::new() };
            let omni = OmniFrame { frame: k, tracks: vec![track], events };
            let status = driver.status();
            ptz.process(t, &omni, &frame, status, &mut driver).unwrap();
        }
        driver.1.iter().map(|p| p.zoom).collect()
    }

    #[test]
    fn a_follow_slews_wide_and_zooms_in_as_it_centres() {
        let law = follow_zooms(None);
        let acquire = follow_zooms(Some(0.35));
        assert!(law[0] > 2.0, "the zoom law asks for {} from the first command", law[0]);
        // 46° off, the cap is 1x; once the camera is on the target the law's zoom is reached.
        assert_eq!(acquire[0], 1.0);
        let last = *acquire.last().unwrap();
        assert!((last - law.last().unwrap()).abs() < 1e-9, "{last} vs {law:?}");
        let first_full = acquire.iter().position(|&z| (z - last).abs() < 1e-9).unwrap();
        assert!(first_full > 5, "zoomed in only as it centred: {acquire:?}");
        assert!(acquire.windows(2).take(first_full).all(|w| w[1] >= w[0] - 0.5), "{acquire:?}");
    }

    #[test]
    fn zoom_is_held_within_the_hysteresis_band() {
        assert_eq!(hold_zoom(4.0, 4.9, 0.25), 4.0);
        assert_eq!(hold_zoom(4.0, 3.3, 0.25), 4.0);
        assert_eq!(hold_zoom(4.0, 5.1, 0.25), 5.1);
        assert_eq!(hold_zoom(4.0, 3.1, 0.25), 3.1);
        let mut a = FollowAim { job: Job::Idle, velocity: Point2::new(1.0, 0.0), zoom: 1.0, last_cmd_s: 0.0, uncut: None };
        a.smooth(Point2::new(2.0, 1.0), 0.25);
        assert_eq!(a.velocity, Point2::new(1.25, 0.25));
        a.smooth(Point2::new(f64::NAN, 0.0), 0.25);
        assert_eq!(a.velocity, Point2::new(1.25, 0.25));
    }

    /// A spurious omni track (nothing in the PTZ frames where it is predicted): with the rule, its
    /// classify job ends once it has stood in the still view without a blob for
    /// `classify_unseen_frames`; without it, only at `classify_max_s`.
    fn spurious_job_end(unseen_frames: u32) -> (f64, &'static str) {
        let models = PtzClassifier::load_dir(&Path::new(env!("CARGO_MANIFEST_DIR")).join("training/models")).unwrap();
        let lut = linear_lut();
        let home = PtzPose::new(0.0, -30.0, 1.0);
        let cfg = PtzLoopConfig { home, classify_unseen_frames: unseen_frames, ..Default::default() };
        let clock = SimClock::new(0.0);
        let mut driver = SimPtzDriver::builder(clock.clone()).dynamics(PtzDynamics::default()).home(home).build().unwrap();
        let mut ptz = PtzPipeline::new(cfg, &lut, &models).unwrap();
        let frame = BgrImage::new(64, 48);
        let c = Point2::new(300.0, 250.0);
        let bbox = Rect::new(c.x - 20.0, c.y - 30.0, 40.0, 60.0);
        let track = OmniTrack { bbox, centroid: c, velocity: Point2::new(0.0, 0.0), ..crate::ptz::scheduler::tests::track(3) };
        for k in 0..200u64 {
            let t = k as f64 / 25.0;
            clock.set(t);
            let mut omni = OmniFrame { frame: k, tracks: vec![track], events: Vec::new() };
            if k == 0 {
                omni.events.push(OmniEvent::EnteredRegion { track_id: 3, frame: 0, theta_deg: 0.0, bbox: track.bbox, centroid: c, velocity: track.velocity });
            }
            let status = driver.status();
            let out = ptz.process(t, &omni, &frame, status, &mut driver).unwrap();
            for e in &out.events {
                if let PtzEvent::Schedule(ScheduleEvent::Finished { track_id: 3, t_s, reason, .. }) = e {
                    return (*t_s, reason);
                }
            }
        }
        panic!("the job never ended");
    }

    #[test]
    fn a_classify_job_on_nothing_ends_once_the_object_should_have_been_seen() {
        let (t, reason) = spurious_job_end(20);
        assert_eq!(reason, "no blob where the object should be");
        // Move and zoom + warm-up (5 frames) + 20 frames without a blob.
        assert!(t > 20.0 / 25.0 && t < 2.0, "{t}");
        let (t, reason) = spurious_job_end(0);
        assert_eq!(reason, "classify time limit");
        assert!(t > 4.0, "{t}");
    }
}
