//! Scheduling one PTZ between two jobs: *classify* (aim ahead of an object that entered the
//! classification region, hold still, classify it as it crosses) and *follow* (track an object of
//! the operator's target class at high resolution).
//!
//! Pure policy: it consumes omni events and track snapshots and says which job the PTZ serves; the
//! PTZ loop turns the job into poses and reports back when a classify job is done. Every decision
//! — start, finish, preemption, skip — is an event with a reason, so the dashboard can show what
//! the camera does and why (Frigate's split: policy here, transport in the driver).
//!
//! Policy ([`SchedulePolicy`]):
//! - `FollowFirst` (default): an operator asked for the target class, so a valid follow target
//!   preempts a classify job; classify jobs queue meanwhile and are skipped when their object has
//!   left the region before the camera is free.
//! - `ClassifyFirst`: classification of every object comes first; following happens only while no
//!   classify job is pending, and is resumed afterwards if its target is still valid.
//!
//! In both, the follow job keeps its first target while that track lives and keeps the target
//! class (and the PTZ loop finds its label valid: [`Scheduler::drop_follow_target`]), then takes
//! the next candidate or the camera goes home. The next candidate is the one the camera reaches
//! soonest (`follow_nearest_first`, from the slew angles the PTZ loop reports each frame), else the
//! oldest; decided classes before provisional ones either way.
//!
//! A pedestrian follow whose track is lost is not over at once: for `follow_handover_s` it waits
//! for a new confirmed track, born since the lost one's last match, near where the lost one would
//! be, and goes on with it (same start, same origin track; the successor carries the target class
//! until its own is decided). The omni tracker loses walkers in merges and gaps and picks them up
//! again a few frames later; the camera is still on the walker then. A pedestrian follow whose
//! track turned round onto another object can likewise look for its walker under a track moving
//! the walker's way (`follow_turn_handover_s`, off by default).
//!
//! With no follow to serve, the camera stands by for the next one (`follow_standby_s`): a track
//! whose region votes so far name the target class and that will soon leave the region, where
//! its class is decided, gets a [`Job::Standby`]: the camera waits, still, where the track will
//! leave, so that the follow starts without a long slew. It preempts a classify job under
//! `FollowFirst`, and waits for an empty queue under `ClassifyFirst`.

use crate::class::ObjectClass;
use crate::geom::{Point2, Rect};
use crate::omni::pipeline::{OmniEvent, OmniFrame, OmniTrack};
use crate::track::heading::HeadingCheck;
use crate::track::tracker::TrackState;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet, VecDeque};
use thiserror::Error;

/// Errors of scheduler configuration.
#[derive(Debug, Error, PartialEq)]
pub enum SchedulerError {
    #[error("scheduler config: {name}: {reason}")]
    Config { name: &'static str, reason: String },
}

/// Which job wins when both want the camera.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SchedulePolicy {
    FollowFirst,
    ClassifyFirst,
}

/// Scheduler settings (validated once).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SchedulerConfig {
    pub policy: SchedulePolicy,
    pub classify_enabled: bool,
    pub follow_enabled: bool,
    /// The class to follow (`None`: no following).
    pub target_class: Option<ObjectClass>,
    /// Longest a classify job may hold the camera, seconds.
    pub classify_max_s: f64,
    /// Classify jobs waiting longer than this are skipped (their object has moved on), seconds.
    pub classify_max_wait_s: f64,
    /// Longest queue of classify jobs; older ones are skipped first.
    pub classify_max_queue: usize,
    /// Follow a track before its omni class is final (it is decided only when the track leaves
    /// the region) once it has at least this many region votes and the target class holds
    /// `follow_early_share` of them; the follow ends if the votes or the final class turn
    /// against the target. The camera then is already on the object when its class is decided
    /// instead of slewing there afterwards. 0 (default): only decided classes are followed. Off
    /// because it did not pay: on `eval --seconds 120 --seed 201 --target-class pedestrian`, 8
    /// votes gave 1866 following frames at 0.740 on target against 1440 at 0.753 without; the
    /// extra frames are the ones where pedestrians cross in the region and the track switches.
    pub follow_early_votes: u32,
    pub follow_early_share: f64,
    /// Take the follow candidate the camera reaches with the smallest slew
    /// ([`Scheduler::set_slew_deg`]) rather than the oldest: every slew costs following frames
    /// off target (latency, travel, overshoot), and a camera sent 140° round loses a second.
    /// Measured in the README.
    pub follow_nearest_first: bool,
    /// How long a follow whose track was lost waits for a successor track, seconds (0: the
    /// follow ends with its track). The omni tracker loses a walker's track in a merge or a gap
    /// and starts a new one on the same walker within a few frames (seeds 201–204: 13 of 15
    /// follows that ended with "track lost" had a new track on their walker within 0.6 s, the
    /// walker in view for up to 48 s more); without a handover the camera left it there. 0.5 s
    /// measured best of 0.5 / 1 / 2 s on those seeds (README). Pedestrian targets only: a car
    /// moves 5–10 px a frame and is lost in merges with the cars of its lane, and following cars
    /// with handovers lost ten points on target with zoom (seeds 201 / 202: 0.567 / 0.471 →
    /// 0.469 / 0.420).
    pub follow_handover_s: f64,
    /// A successor must be a matched, confirmed track within this distance of where the lost
    /// track would be now (its last matched position moved on by its velocity), omni px.
    pub follow_handover_radius_px: f64,
    /// A successor must not move against the lost track: when both move at least
    /// [`HANDOVER_MIN_SPEED_PX`], the cosine between their velocities is at least this (−1:
    /// any way). Two walkers meeting on the sidewalk are one blob for a while, and the track
    /// that comes out of it where the lost one would be can be the other walker, walking the
    /// other way (seed 219: an 18 s follow of the wrong walker; README, "Shipped: a lost walker
    /// is not handed over to a track walking the other way", for what it costs elsewhere).
    pub follow_handover_min_cos: f64,
    /// Classify jobs for a track the omni tracker started when it split a track at a turn or at
    /// a merge's exit (`TrackerConfig::split_on_reversal`, `split_on_merge_exit`; the second
    /// only after the region). Its object entered the region under another track
    /// and had its job then. Seeds 201–204, 120 s (objects with a PTZ vote / hybrid answers
    /// right): `skip` 183 / 173, `last` 175 / 166, `queue` 167 / 162: more jobs for one camera
    /// cost more objects their view than the successors gain.
    pub split_successor_jobs: SplitSuccessorJobs,
    /// How long a pedestrian follow whose track turned round (the omni tracker split it, or the
    /// PTZ loop's follow guard saw the turn) looks for its walker under another track, seconds
    /// (0: the follow ends at once). The turned track is on the object it met; the walker goes
    /// on the way the track went before the turn, and is picked up by the nearest matched,
    /// confirmed track moving that way near where the walker would be
    /// (`follow_handover_radius_px`), born since the turn began. Meanwhile the camera goes on
    /// where the walker should be. Off (0) by default: on seeds 201–204 (120 s, delay lead)
    /// 0.5 s gave 4268 on-target frames against 4107 but 0.901 of the following frames on
    /// target against 0.909 (1 s: 4290, 0.897). The follows it keeps go on into the crowd
    /// that took their track, and displace the next target's follow (README).
    pub follow_turn_handover_s: f64,
    /// Which queued classify job the camera serves next. Seeds 201–204, 120 s (objects with a
    /// PTZ vote / hybrid answers right / system answers right): oldest 187 / 179 / 233, newest
    /// 184 / 177 / 234, nearest 185 / 174 / 230. Oldest first stays.
    pub classify_order: ClassifyOrder,
    /// Stand by for a likely follow target: with no follow to serve, a track still in the region
    /// whose votes so far name the target class (at least `follow_standby_votes`, the target
    /// holding `follow_standby_share` of them) and that should leave the region — where its
    /// class is decided — within this many seconds sends the camera to where it will leave, to
    /// hold still there (a [`Job::Standby`]; under `FollowFirst` it preempts a classify job).
    /// The follow then begins with the camera on its object: a follow's first slew (up to 140°,
    /// over a second) was 8 % of the following frames, all off target. Nothing is followed
    /// before the class is decided (unlike `follow_early_votes`). 0: off. 1.5 s (default): on
    /// seeds 201–204 (120 s, pedestrian target, delay lead) the same 4517 following frames went
    /// from 0.909 to 0.950 on target (2.5 s: 0.950), on the held-out 205–208 from 0.719 to
    /// 0.741, cars (201 / 202) with zoom from 0.525 / 0.571 to 0.647 / 0.638, without from
    /// 0.673 / 0.752 to 0.803 / 0.829; the classify jobs it preempts cost objects their PTZ vote
    /// while following (README).
    pub follow_standby_s: f64,
    pub follow_standby_votes: u32,
    pub follow_standby_share: f64,
}

/// The order queued classify jobs are served in ([`SchedulerConfig::classify_order`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClassifyOrder {
    /// The one that entered the region first (its object leaves it first).
    Oldest,
    /// The newest (its object has the longest time left in the region).
    Newest,
    /// The one the camera reaches with the smallest slew ([`Scheduler::set_slew_deg`]).
    Nearest,
}

/// What a split's successor track gets ([`SchedulerConfig::split_successor_jobs`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SplitSuccessorJobs {
    /// No classify job (it is classified in passing if it crosses another job's view).
    Skip,
    /// Queued, but served only when no other queued job can be.
    Last,
    /// Queued like any track that entered the region.
    Queue,
}

impl Default for SchedulerConfig {
    fn default() -> Self {
        Self {
            policy: SchedulePolicy::FollowFirst,
            classify_enabled: true,
            follow_enabled: true,
            target_class: None,
            classify_max_s: 4.0,
            classify_max_wait_s: 1.5,
            classify_max_queue: 8,
            follow_early_votes: 0,
            follow_early_share: 0.6,
            follow_nearest_first: true,
            follow_handover_s: 0.5,
            follow_handover_radius_px: 20.0,
            follow_handover_min_cos: 0.0,
            split_successor_jobs: SplitSuccessorJobs::Skip,
            follow_turn_handover_s: 0.0,
            classify_order: ClassifyOrder::Oldest,
            follow_standby_s: 1.5,
            follow_standby_votes: 8,
            follow_standby_share: 0.6,
        }
    }
}

impl SchedulerConfig {
    pub fn validate(&self) -> Result<(), SchedulerError> {
        let bad = |name, reason: &str| Err(SchedulerError::Config { name, reason: reason.into() });
        if !(self.classify_max_s.is_finite() && self.classify_max_s > 0.0) {
            return bad("classify_max_s", "must be > 0");
        }
        if !(self.classify_max_wait_s.is_finite() && self.classify_max_wait_s >= 0.0) {
            return bad("classify_max_wait_s", "must be ≥ 0");
        }
        if !(self.follow_early_share > 0.5 && self.follow_early_share <= 1.0) {
            return bad("follow_early_share", "must be in (0.5, 1]");
        }
        if !(self.follow_standby_s.is_finite() && self.follow_standby_s >= 0.0) {
            return bad("follow_standby_s", "must be ≥ 0");
        }
        if !(self.follow_standby_share > 0.5 && self.follow_standby_share <= 1.0) {
            return bad("follow_standby_share", "must be in (0.5, 1]");
        }
        if !(self.follow_handover_s.is_finite() && self.follow_handover_s >= 0.0) {
            return bad("follow_handover_s", "must be ≥ 0");
        }
        if !(self.follow_turn_handover_s.is_finite() && self.follow_turn_handover_s >= 0.0) {
            return bad("follow_turn_handover_s", "must be ≥ 0");
        }
        if !(self.follow_handover_radius_px.is_finite() && self.follow_handover_radius_px > 0.0) {
            return bad("follow_handover_radius_px", "must be > 0");
        }
        if !(self.follow_handover_min_cos.is_finite() && (-1.0..=1.0).contains(&self.follow_handover_min_cos)) {
            return bad("follow_handover_min_cos", "must be in [-1, 1]");
        }
        if self.classify_max_queue == 0 {
            return bad("classify_max_queue", "must be ≥ 1");
        }
        Ok(())
    }
}

/// What the PTZ is doing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "mode", rename_all = "snake_case")]
pub enum Job {
    /// Nothing to do: at (or going to) home.
    Idle,
    Classify { track_id: u64, since_s: f64 },
    /// `origin_track_id`: the track the follow began on; `track_id` is its successor after a
    /// handover (`follow_handover_s`), the same object as far as the omni side can tell.
    Follow { track_id: u64, since_s: f64, origin_track_id: u64 },
    /// Holding still where `track_id`, likely of the target class, will leave the region
    /// (`follow_standby_s`): not following it, waiting for its class.
    Standby { track_id: u64, since_s: f64 },
}

impl Job {
    pub fn track_id(&self) -> Option<u64> {
        match self {
            Job::Idle => None,
            Job::Classify { track_id, .. } | Job::Follow { track_id, .. } | Job::Standby { track_id, .. } => Some(*track_id),
        }
    }
}

/// The kind of a job, for events.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JobKind {
    Classify,
    Follow,
    Standby,
}

/// A scheduling decision, with its reason.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum ScheduleEvent {
    Started { kind: JobKind, track_id: u64, t_s: f64, reason: &'static str },
    Finished { kind: JobKind, track_id: u64, t_s: f64, reason: &'static str },
    Skipped { kind: JobKind, track_id: u64, t_s: f64, reason: &'static str },
    WentHome { t_s: f64 },
}

/// Where the followed track was last matched to a blob, for finding its successor.
#[derive(Debug, Clone, Copy)]
struct LastSeen {
    track_id: u64,
    centroid: Point2,
    /// px per omni frame.
    velocity: Point2,
    /// Omni frames since that match.
    frames_ago: u32,
    /// The highest track id alive at that match: a successor is a newer track (the tracks
    /// around the lost one then are the objects it merged with, not it).
    newest_id: u64,
}

/// A follow whose track was lost or turned round, waiting for a successor.
#[derive(Debug, Clone, Copy)]
struct Handover {
    from: HandoverFrom,
    /// When the wait began.
    since_s: f64,
}

/// Why a follow waits for a successor, and where its object should be.
#[derive(Debug, Clone, Copy)]
enum HandoverFrom {
    /// The track was lost (`follow_handover_s`): a newer track near where it would be.
    Lost(LastSeen),
    /// The track turned round onto another object (`follow_turn_handover_s`).
    TurnedRound(Walker),
}

/// Where a followed walker is estimated to be after its track turned round onto another object.
#[derive(Debug, Clone, Copy)]
struct Walker {
    /// The track that turned round.
    track_id: u64,
    /// The walker's estimated position now, omni px, and its box size before the turn.
    at: Point2,
    size: (f64, f64),
    /// Its velocity before the turn, px per omni frame.
    velocity: Point2,
    /// The turned track's split successor (on the other object, never a candidate).
    split_successor: Option<u64>,
    /// The highest track id alive when the turn began: the walker's successor is a newer track
    /// (the older ones around it then were the objects of the encounter).
    newest_id: u64,
}

impl HandoverFrom {
    /// The track the follow lost.
    fn track_id(&self) -> u64 {
        match self {
            HandoverFrom::Lost(l) => l.track_id,
            HandoverFrom::TurnedRound(w) => w.track_id,
        }
    }
}

/// One omni frame of the followed object's path.
#[derive(Debug, Clone, Copy)]
struct PathPoint {
    centroid: Point2,
    /// Its track's box (w, h), omni px.
    size: (f64, f64),
    /// The highest track id alive then.
    newest_id: u64,
}

/// The heading windows (omni frames) a turn is judged on ([`HeadingCheck::ROAD`]): the walker's
/// velocity comes from the older one, and it was last under its track where the recent one began.
const TURN: HeadingCheck = HeadingCheck::ROAD;
/// A turned-round walker's successor moves the walker's way: the cosine between the two
/// velocities is at least this.
const TURN_SUCCESSOR_MIN_COS: f64 = 0.5;
/// … at between these multiples of the walker's speed before the turn.
const TURN_SUCCESSOR_SPEED_RATIO: (f64, f64) = (0.5, 2.0);
/// Below this speed (omni px per frame) a track's heading is noise, and
/// `follow_handover_min_cos` does not judge it (a walker far out in the fisheye moves ~0.2).
pub const HANDOVER_MIN_SPEED_PX: f64 = 0.1;

/// Why a standby job starts.
const STANDBY_REASON: &str = "likely target about to leave the region: waiting where it will";

#[derive(Debug, Clone, Copy)]
struct Pending {
    track_id: u64,
    entered_s: f64,
}

/// The one-PTZ scheduler. Owned by the PTZ loop thread.
#[derive(Debug, Clone)]
pub struct Scheduler {
    cfg: SchedulerConfig,
    job: Job,
    classify_queue: VecDeque<Pending>,
    /// Decided omni class of each live confirmed track (for follow candidates).
    classes: BTreeMap<u64, Option<ObjectClass>>,
    /// Follow candidates in the order their class became known.
    follow_order: Vec<u64>,
    /// Live tracks still in the region whose votes so far name a class (`follow_early_votes`).
    provisional: BTreeMap<u64, ObjectClass>,
    /// Live tracks whose label the PTZ loop found no longer valid ([`Scheduler::drop_follow_target`]):
    /// never followed again.
    rejected: BTreeSet<u64>,
    /// The camera's slew to each live track, degrees (`follow_nearest_first`).
    slew_deg: BTreeMap<u64, f64>,
    /// The followed track's last match (updated every omni frame of a follow).
    last_seen: Option<LastSeen>,
    handover: Option<Handover>,
    /// Tracks that took over a lost follow target: they carry its class until their own is
    /// decided.
    successors: BTreeSet<u64>,
    /// Live tracks the omni tracker started when it split a track (`OmniEvent::Split`, at a turn
    /// or a merge's exit): on the object the split track had switched to, so never a follow's
    /// successor.
    split_successors: BTreeSet<u64>,
    /// The followed object's omni positions, one per omni frame, oldest first, over
    /// [`TURN`]'s windows (kept across handovers: the same object), each with the newest track
    /// id alive then; `path_origin` is the follow's origin track.
    path: VecDeque<PathPoint>,
    path_origin: Option<u64>,
    /// The last omni frame's time and the smoothed omni frame interval, seconds (for the
    /// tracks' exit times).
    last_omni_s: Option<f64>,
    omni_dt_s: Option<f64>,
    /// The standby candidate of the last omni frame (track, seconds to its region exit) and the
    /// standby job's track's predicted time to its exit, seconds from that frame
    /// (`follow_standby_s`).
    standby_next: Option<(u64, f64)>,
    standby_exit_s: Option<f64>,
}

impl Scheduler {
    pub fn new(cfg: SchedulerConfig) -> Result<Self, SchedulerError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            job: Job::Idle,
            classify_queue: VecDeque::new(),
            classes: BTreeMap::new(),
            follow_order: Vec::new(),
            provisional: BTreeMap::new(),
            rejected: BTreeSet::new(),
            slew_deg: BTreeMap::new(),
            last_seen: None,
            handover: None,
            successors: BTreeSet::new(),
            split_successors: BTreeSet::new(),
            path: VecDeque::new(),
            path_origin: None,
            last_omni_s: None,
            omni_dt_s: None,
            standby_next: None,
            standby_exit_s: None,
        })
    }

    pub fn config(&self) -> &SchedulerConfig {
        &self.cfg
    }

    /// How far the camera would slew to each live track now (degrees; the PTZ loop computes it
    /// from the LUT before each omni frame). Tracks without an entry count as farthest.
    pub fn set_slew_deg(&mut self, slew_deg: BTreeMap<u64, f64>) {
        self.slew_deg = slew_deg;
    }

    pub fn job(&self) -> Job {
        self.job
    }
    /// Whether the follow job waits for a successor of its lost or turned track.
    pub fn awaiting_successor(&self) -> bool {
        self.handover.is_some()
    }
    /// While a follow whose track turned round looks for its walker: where the walker should be
    /// now, as a track the camera can be steered to (the id of the track that turned; its box
    /// size from before the turn; its velocity from before the turn). The camera goes on with
    /// the walker instead of holding where the other object took the track.
    pub fn turned_walker(&self) -> Option<OmniTrack> {
        let Some(Handover { from: HandoverFrom::TurnedRound(w), .. }) = self.handover else { return None };
        let (bw, bh) = w.size;
        Some(OmniTrack::at_box(w.track_id, Rect::new(w.at.x - bw / 2.0, w.at.y - bh / 2.0, bw, bh), w.velocity))
    }
    /// A standby job's predicted time until its track leaves the region, seconds from the last
    /// omni frame (where the camera should wait for it).
    pub fn standby_exit_s(&self) -> Option<f64> {
        self.standby_exit_s.filter(|_| matches!(self.job, Job::Standby { .. }))
    }
    /// Track ids waiting for a classify job, oldest first.
    pub fn classify_queue(&self) -> Vec<u64> {
        self.classify_queue.iter().map(|p| p.track_id).collect()
    }

    /// Changes the target class (operator action); a follow job on another class ends at once.
    pub fn set_target_class(&mut self, class: Option<ObjectClass>, t_s: f64) -> Vec<ScheduleEvent> {
        let changed = self.cfg.target_class != class;
        self.cfg.target_class = class;
        let mut ev = Vec::new();
        if let (Job::Standby { track_id, .. }, true) = (self.job, changed) {
            ev.push(ScheduleEvent::Finished { kind: JobKind::Standby, track_id, t_s, reason: "target class changed" });
            self.job = Job::Idle;
        }
        if let Job::Follow { track_id, .. } = self.job {
            // A follow waiting for a successor has no live track to ask: it ends if the class changed.
            let waiting = self.handover.is_some_and(|h| h.from.track_id() == track_id);
            if (waiting && changed) || (!waiting && !self.is_target(track_id)) {
                ev.push(ScheduleEvent::Finished { kind: JobKind::Follow, track_id, t_s, reason: "target class changed" });
                self.job = Job::Idle;
            }
        }
        self.pick(t_s, &mut ev);
        ev
    }

    pub fn set_follow_enabled(&mut self, on: bool, t_s: f64) -> Vec<ScheduleEvent> {
        self.cfg.follow_enabled = on;
        let mut ev = Vec::new();
        match (on, self.job) {
            (false, Job::Follow { track_id, .. }) => {
                ev.push(ScheduleEvent::Finished { kind: JobKind::Follow, track_id, t_s, reason: "following turned off" });
                self.job = Job::Idle;
            }
            (false, Job::Standby { track_id, .. }) => {
                ev.push(ScheduleEvent::Finished { kind: JobKind::Standby, track_id, t_s, reason: "following turned off" });
                self.job = Job::Idle;
            }
            _ => {}
        }
        self.pick(t_s, &mut ev);
        ev
    }

    /// The PTZ loop finished classifying `track_id` (it saw the object cross, or gave up).
    pub fn classify_done(&mut self, track_id: u64, t_s: f64, reason: &'static str) -> Vec<ScheduleEvent> {
        let mut ev = Vec::new();
        if let Job::Classify { track_id: current, .. } = self.job {
            if current == track_id {
                ev.push(ScheduleEvent::Finished { kind: JobKind::Classify, track_id, t_s, reason });
                self.job = Job::Idle;
                self.pick(t_s, &mut ev);
            }
        }
        ev
    }

    /// The followed track no longer carries its label (the PTZ loop saw it behave as no object of
    /// the target class can: it switched to another object): the follow ends, the track is never
    /// followed again, and the next candidate is taken. No handover here: a new track near where
    /// the switched one was before the switch was, on seeds 201–204, mostly another object of
    /// the same encounter (on target 0.887 → 0.698 with it).
    pub fn drop_follow_target(&mut self, track_id: u64, t_s: f64, reason: &'static str) -> Vec<ScheduleEvent> {
        let mut ev = Vec::new();
        self.rejected.insert(track_id);
        if let Job::Follow { track_id: current, .. } = self.job {
            if current == track_id {
                ev.push(ScheduleEvent::Finished { kind: JobKind::Follow, track_id, t_s, reason });
                self.job = Job::Idle;
                self.pick(t_s, &mut ev);
            }
        }
        ev
    }

    /// The followed track turned round (the PTZ loop's follow guard saw it): it is on an object
    /// coming the other way. The track is never followed again; a pedestrian follow looks for
    /// its walker under another track for `follow_turn_handover_s`
    /// ([`Self::drop_follow_target`] when there is nothing to look from).
    pub fn follow_target_turned(&mut self, track_id: u64, t_s: f64, reason: &'static str) -> Vec<ScheduleEvent> {
        let following = matches!(self.job, Job::Follow { track_id: cur, .. } if cur == track_id);
        if following && self.handover.is_none() && self.await_walker(track_id, None, t_s) {
            self.rejected.insert(track_id);
            return Vec::new();
        }
        self.drop_follow_target(track_id, t_s, reason)
    }

    /// A queued track was classified while the PTZ served another job (it crossed the same
    /// view): it leaves the queue without a job of its own.
    pub fn classified_in_passing(&mut self, track_id: u64, t_s: f64) -> Vec<ScheduleEvent> {
        let mut ev = Vec::new();
        if let Some(pos) = self.classify_queue.iter().position(|p| p.track_id == track_id) {
            self.classify_queue.remove(pos);
            ev.push(ScheduleEvent::Skipped { kind: JobKind::Classify, track_id, t_s, reason: "classified in passing while the PTZ served another object" });
        }
        ev
    }

    /// Ingests one omni frame (its events and live tracks) at time `t_s`.
    pub fn on_omni(&mut self, t_s: f64, frame: &OmniFrame) -> Vec<ScheduleEvent> {
        let mut ev = Vec::new();
        // Splits first: a successor confirmed at once (`confirm_hits` 1) enters in the same frame.
        for e in &frame.events {
            if let OmniEvent::Split { track_id, successor, .. } = *e {
                self.split_successors.extend(successor);
                let following = matches!(self.job, Job::Follow { track_id: cur, .. } if cur == track_id);
                // Not a lost track to wait for near where it was: it had switched objects.
                if let (true, Some(Handover { from: HandoverFrom::TurnedRound(w), .. })) = (following, self.handover.as_mut()) {
                    // The follow guard saw the turn first: already looking for the walker.
                    w.split_successor = successor;
                } else if following && !self.await_walker(track_id, successor, t_s) {
                    ev.push(ScheduleEvent::Finished { kind: JobKind::Follow, track_id, t_s, reason: "the track turned round: it switched to an object coming the other way" });
                    self.job = Job::Idle;
                }
            }
        }
        for e in &frame.events {
            match *e {
                OmniEvent::EnteredRegion { track_id, .. } if self.split_successors.contains(&track_id) && self.cfg.split_successor_jobs == SplitSuccessorJobs::Skip => {
                    ev.push(ScheduleEvent::Skipped { kind: JobKind::Classify, track_id, t_s, reason: "the successor of a split track: its object entered under another track" });
                }
                OmniEvent::EnteredRegion { track_id, .. } if self.cfg.classify_enabled => {
                    self.classify_queue.push_back(Pending { track_id, entered_s: t_s });
                    while self.classify_queue.len() > self.cfg.classify_max_queue {
                        if let Some(old) = self.classify_queue.pop_front() {
                            ev.push(ScheduleEvent::Skipped { kind: JobKind::Classify, track_id: old.track_id, t_s, reason: "classify queue full" });
                        }
                    }
                }
                OmniEvent::Classified { track_id, class, .. } => {
                    self.classes.insert(track_id, class);
                    if !self.follow_order.contains(&track_id) {
                        self.follow_order.push(track_id);
                    }
                }
                OmniEvent::Lost { track_id, .. } => self.forget(track_id, t_s, &mut ev),
                _ => {}
            }
        }
        self.provisional.clear();
        if self.cfg.follow_early_votes > 0 {
            for t in frame.tracks.iter().filter(|t| t.in_region && !self.classes.contains_key(&t.id)) {
                let n: u32 = t.votes.iter().sum();
                let (best, &k) = t.votes.iter().enumerate().max_by_key(|(_, &k)| k).unwrap_or((0, &0));
                if n >= self.cfg.follow_early_votes && k as f64 >= self.cfg.follow_early_share * n as f64 {
                    if let Some(c) = ObjectClass::from_index(best) {
                        self.provisional.insert(t.id, c);
                    }
                }
            }
        }
        // Tracks that vanished from the live list without a Lost event are forgotten too.
        let live: Vec<u64> = frame.tracks.iter().map(|t| t.id).collect();
        let gone: Vec<u64> = self.classes.keys().copied().filter(|id| !live.contains(id)).collect();
        for id in gone {
            self.forget(id, t_s, &mut ev);
        }
        self.rejected.retain(|id| live.contains(id));
        self.successors.retain(|id| live.contains(id));
        self.split_successors.retain(|id| live.contains(id));
        if let Some(last) = self.last_omni_s.replace(t_s) {
            let dt = t_s - last;
            if dt > 0.0 {
                self.omni_dt_s = Some(self.omni_dt_s.map_or(dt, |s| 0.9 * s + 0.1 * dt));
            }
        }
        self.update_standby(t_s, frame, &mut ev);
        self.hand_over(t_s, frame, &mut ev);
        if let (Job::Follow { track_id, .. }, None) = (self.job, self.handover) {
            if !self.is_target(track_id) {
                ev.push(ScheduleEvent::Finished { kind: JobKind::Follow, track_id, t_s, reason: "its class is no longer the target class" });
                self.job = Job::Idle;
            }
        }
        if let Job::Classify { track_id, since_s } = self.job {
            if t_s - since_s > self.cfg.classify_max_s {
                ev.push(ScheduleEvent::Finished { kind: JobKind::Classify, track_id, t_s, reason: "classify time limit" });
                self.job = Job::Idle;
            }
        }
        self.pick(t_s, &mut ev);
        self.note_followed(frame);
        ev
    }

    fn forget(&mut self, track_id: u64, t_s: f64, ev: &mut Vec<ScheduleEvent>) {
        self.classes.remove(&track_id);
        self.rejected.remove(&track_id);
        self.follow_order.retain(|&id| id != track_id);
        if let Some(pos) = self.classify_queue.iter().position(|p| p.track_id == track_id) {
            self.classify_queue.remove(pos);
            ev.push(ScheduleEvent::Skipped { kind: JobKind::Classify, track_id, t_s, reason: "track lost before the PTZ was free" });
        }
        // The follow arm keeps its `if`: `await_successor` changes the schedule, which a match
        // guard should not.
        #[allow(clippy::collapsible_match)]
        match self.job {
            Job::Classify { track_id: cur, .. } if cur == track_id => {
                ev.push(ScheduleEvent::Finished { kind: JobKind::Classify, track_id, t_s, reason: "track lost" });
                self.job = Job::Idle;
            }
            Job::Standby { track_id: cur, .. } if cur == track_id => {
                ev.push(ScheduleEvent::Finished { kind: JobKind::Standby, track_id, t_s, reason: "track lost" });
                self.job = Job::Idle;
            }
            Job::Follow { track_id: cur, .. } if cur == track_id => {
                if self.handover.is_none() && !self.await_successor(track_id, t_s) {
                    ev.push(ScheduleEvent::Finished { kind: JobKind::Follow, track_id, t_s, reason: "track lost" });
                    self.job = Job::Idle;
                }
            }
            _ => {}
        }
    }

    /// Whether `track_id`'s class is the target: its decided omni class or, before that, its
    /// provisional one; a successor of a lost follow target ([`Self::hand_over`]) carries the
    /// target class unless its own decided class is another one.
    fn is_target(&self, track_id: u64) -> bool {
        let Some(target) = self.cfg.target_class else { return false };
        if self.rejected.contains(&track_id) {
            return false;
        }
        let successor = self.successors.contains(&track_id);
        match self.classes.get(&track_id) {
            Some(Some(decided)) => *decided == target,
            Some(None) => successor,
            None => successor || self.provisional.get(&track_id) == Some(&target),
        }
    }

    /// Keeps where the followed track was last matched to a blob, and the followed object's path.
    fn note_followed(&mut self, frame: &OmniFrame) {
        let Job::Follow { track_id, origin_track_id, .. } = self.job else {
            self.last_seen = None;
            self.path.clear();
            self.path_origin = None;
            return;
        };
        if self.path_origin != Some(origin_track_id) {
            self.path.clear();
            self.path_origin = Some(origin_track_id);
        }
        // Waiting for a successor: the job's track is gone, or on another object.
        if self.handover.is_some() {
            return;
        }
        let Some(t) = frame.tracks.iter().find(|t| t.id == track_id) else { return };
        if self.path.len() == TURN.recent + TURN.older {
            self.path.pop_front();
        }
        let newest_id = frame.tracks.iter().map(|t| t.id).max().unwrap_or(track_id);
        self.path.push_back(PathPoint { centroid: t.centroid, size: (t.bbox.w, t.bbox.h), newest_id });
        self.last_seen = match (t.state, self.last_seen) {
            (TrackState::Confirmed, _) => Some(LastSeen { track_id, centroid: t.centroid, velocity: t.velocity, frames_ago: 0, newest_id }),
            (_, Some(l)) if l.track_id == track_id => Some(LastSeen { frames_ago: l.frames_ago + 1, ..l }),
            _ => None,
        };
    }

    /// Starts waiting for a successor of the lost `track_id` from its last match; false when
    /// there is nothing to wait from (handover off, not a pedestrian target, or no match of the
    /// track seen).
    fn await_successor(&mut self, track_id: u64, t_s: f64) -> bool {
        let on = self.cfg.follow_handover_s > 0.0 && self.cfg.target_class == Some(ObjectClass::Pedestrian);
        let Some(lost) = self.last_seen.filter(|l| l.track_id == track_id && on) else { return false };
        self.handover = Some(Handover { from: HandoverFrom::Lost(lost), since_s: t_s });
        true
    }

    /// Starts looking for the walker of `track_id`, which turned round onto another object
    /// (`split_successor`: the tracker's new track on that object); false when there is nothing
    /// to look from (off, not a pedestrian target, or too short a path).
    ///
    /// The turn is judged on [`TURN`]'s windows: the walker was under the track where the recent
    /// window began, and goes on at the mean velocity of the older one.
    fn await_walker(&mut self, track_id: u64, split_successor: Option<u64>, t_s: f64) -> bool {
        let on = self.cfg.follow_turn_handover_s > 0.0 && self.cfg.target_class == Some(ObjectClass::Pedestrian);
        let n = self.path.len();
        // At least half the older window, for a velocity that is not noise.
        if !on || n < TURN.recent + TURN.older / 2 {
            return false;
        }
        let (first, PathPoint { centroid: turn, size, newest_id }) = (self.path[0].centroid, self.path[n - 1 - TURN.recent]);
        let steps = (n - 1 - TURN.recent) as f64;
        let velocity = Point2::new((turn.x - first.x) / steps, (turn.y - first.y) / steps);
        if velocity.x.hypot(velocity.y) < TURN.min_speed_px {
            return false;
        }
        let ahead = TURN.recent as f64;
        let at = Point2::new(turn.x + velocity.x * ahead, turn.y + velocity.y * ahead);
        self.handover = Some(Handover { from: HandoverFrom::TurnedRound(Walker { track_id, at, size, velocity, split_successor, newest_id }), since_s: t_s });
        true
    }

    /// A follow waiting for a successor of its lost track: the matched confirmed track born
    /// since the lost one's last match, not moving against it (`follow_handover_min_cos`), and
    /// nearest to where the lost one would be now takes over (`follow_handover_radius_px`),
    /// keeping the follow's start and origin; none within
    /// `follow_handover_s` ends the follow.
    fn hand_over(&mut self, t_s: f64, frame: &OmniFrame, ev: &mut Vec<ScheduleEvent>) {
        let Some(h) = self.handover.take() else { return };
        let Job::Follow { track_id: lost_id, .. } = self.job else { return };
        if lost_id != h.from.track_id() {
            return;
        }
        let lost = match h.from {
            HandoverFrom::Lost(lost) => lost,
            HandoverFrom::TurnedRound(walker) => return self.find_walker(t_s, frame, h.since_s, walker, ev),
        };
        let lost = LastSeen { frames_ago: lost.frames_ago + 1, ..lost };
        let ahead = lost.frames_ago as f64;
        let expected = Point2::new(lost.centroid.x + lost.velocity.x * ahead, lost.centroid.y + lost.velocity.y * ahead);
        let min_cos = self.cfg.follow_handover_min_cos;
        let not_against = |v: Point2| {
            let (a, b) = (v.x.hypot(v.y), lost.velocity.x.hypot(lost.velocity.y));
            a < HANDOVER_MIN_SPEED_PX || b < HANDOVER_MIN_SPEED_PX || (v.x * lost.velocity.x + v.y * lost.velocity.y) / (a * b) >= min_cos
        };
        if let Some(next) = self.nearest_successor(frame, expected, |t| t.id > lost.newest_id && !self.split_successors.contains(&t.id) && not_against(t.velocity)) {
            let reasons = ("track lost: handed over to a new track on its object", "took over a lost follow target");
            self.take_over(next, t_s, reasons, ev);
        } else if t_s - h.since_s >= self.cfg.follow_handover_s {
            ev.push(ScheduleEvent::Finished { kind: JobKind::Follow, track_id: lost_id, t_s, reason: "track lost" });
            self.job = Job::Idle;
        } else {
            self.handover = Some(Handover { from: HandoverFrom::Lost(lost), ..h });
        }
    }

    /// A follow whose track turned round: the matched confirmed track nearest to where the walker
    /// would be now, moving its way, takes over (any track but the turned one and its split
    /// successor, which are on the other object); none within `follow_turn_handover_s` ends it.
    fn find_walker(&mut self, t_s: f64, frame: &OmniFrame, since_s: f64, walker: Walker, ev: &mut Vec<ScheduleEvent>) {
        let Job::Follow { track_id: turned, .. } = self.job else { return };
        let w = Walker { at: Point2::new(walker.at.x + walker.velocity.x, walker.at.y + walker.velocity.y), ..walker };
        let speed = w.velocity.x.hypot(w.velocity.y);
        // The walker's way and about its speed (a new track's first velocities are noisy: it
        // may qualify a few frames later).
        let moves_its_way = |v: Point2| {
            let s = v.x.hypot(v.y);
            let ratio = s / speed;
            (TURN_SUCCESSOR_SPEED_RATIO.0..=TURN_SUCCESSOR_SPEED_RATIO.1).contains(&ratio) && (v.x * w.velocity.x + v.y * w.velocity.y) / (s * speed) >= TURN_SUCCESSOR_MIN_COS
        };
        let successor = self.nearest_successor(frame, w.at, |t| t.id > w.newest_id && t.id != turned && Some(t.id) != w.split_successor && moves_its_way(t.velocity));
        if let Some(next) = successor {
            let reasons = ("the track turned round: handed over to a track on its walker", "took over a follow target whose track turned round");
            self.take_over(next, t_s, reasons, ev);
            // Its last frames were on the other object.
            self.path.clear();
        } else if t_s - since_s >= self.cfg.follow_turn_handover_s {
            ev.push(ScheduleEvent::Finished { kind: JobKind::Follow, track_id: turned, t_s, reason: "the track turned round: it switched to an object coming the other way" });
            self.job = Job::Idle;
        } else {
            self.handover = Some(Handover { from: HandoverFrom::TurnedRound(w), since_s });
        }
    }

    /// The matched, confirmed track nearest to `at`, within `follow_handover_radius_px`, that
    /// `accept` takes: never a rejected one, nor one decided as another class than the target.
    fn nearest_successor(&self, frame: &OmniFrame, at: Point2, accept: impl Fn(&OmniTrack) -> bool) -> Option<u64> {
        let other_class = |id: u64| matches!(self.classes.get(&id), Some(Some(c)) if Some(*c) != self.cfg.target_class);
        frame
            .tracks
            .iter()
            .filter(|t| t.state == TrackState::Confirmed && !self.rejected.contains(&t.id) && !other_class(t.id) && accept(t))
            .map(|t| (t.id, t.centroid.dist(at)))
            .filter(|&(_, d)| d <= self.cfg.follow_handover_radius_px)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(id, _)| id)
    }

    /// Track `next` takes the follow over (same start, same origin track) and carries the
    /// target class until its own is decided; `reasons`: the old track's finish, `next`'s start.
    fn take_over(&mut self, next: u64, t_s: f64, reasons: (&'static str, &'static str), ev: &mut Vec<ScheduleEvent>) {
        let Job::Follow { track_id, since_s, origin_track_id } = self.job else { return };
        ev.push(ScheduleEvent::Finished { kind: JobKind::Follow, track_id, t_s, reason: reasons.0 });
        ev.push(ScheduleEvent::Started { kind: JobKind::Follow, track_id: next, t_s, reason: reasons.1 });
        self.successors.insert(next);
        self.job = Job::Follow { track_id: next, since_s, origin_track_id };
    }

    /// The standby candidate of this frame (`follow_standby_s`), and the end of a standby job
    /// whose track's class was decided (the follow, if it is the target, starts in
    /// [`Self::pick`]) or that no longer qualifies.
    fn update_standby(&mut self, t_s: f64, frame: &OmniFrame, ev: &mut Vec<ScheduleEvent>) {
        self.standby_next = None;
        self.standby_exit_s = None;
        let (Some(target), Some(dt)) = (self.cfg.target_class.filter(|_| self.cfg.follow_standby_s > 0.0 && self.cfg.follow_enabled), self.omni_dt_s) else {
            return;
        };
        let likely = |t: &OmniTrack| {
            let n: u32 = t.votes.iter().sum();
            let k = t.votes[target.index()];
            t.state == TrackState::Confirmed && n >= self.cfg.follow_standby_votes && k as f64 >= self.cfg.follow_standby_share * n as f64 && !self.rejected.contains(&t.id) && !self.classes.contains_key(&t.id)
        };
        let exit_s = |t: &OmniTrack| t.exit_frames.map(|f| f * dt);
        let next = frame
            .tracks
            .iter()
            .filter(|t| t.in_region && likely(t))
            .filter_map(|t| exit_s(t).filter(|&s| s <= self.cfg.follow_standby_s).map(|s| (t.id, s)))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let Job::Standby { track_id, .. } = self.job else {
            self.standby_next = next;
            return;
        };
        let current = match frame.tracks.iter().find(|t| t.id == track_id) {
            _ if self.classes.contains_key(&track_id) => Err("its class was decided"),
            Some(t) if likely(t) => match exit_s(t) {
                // Heading back into the region, or slower: its exit is no longer near.
                Some(s) if s <= 2.0 * self.cfg.follow_standby_s => Ok(s),
                _ => Err("it no longer heads out of the region"),
            },
            Some(_) => Err("its votes no longer name the target class"),
            None => Err("track lost"),
        };
        self.standby_next = next;
        match current {
            Ok(s) => self.standby_exit_s = Some(s),
            Err(reason) => {
                ev.push(ScheduleEvent::Finished { kind: JobKind::Standby, track_id, t_s, reason });
                self.job = Job::Idle;
            }
        }
    }

    /// Decided targets first, then provisional ones; within each, the smallest slew
    /// (`follow_nearest_first`) or the oldest (decision, track).
    fn follow_candidate(&self) -> Option<u64> {
        if !self.cfg.follow_enabled {
            return None;
        }
        let pick = |ids: &mut dyn Iterator<Item = u64>| -> Option<u64> {
            let mut targets = ids.filter(|&id| self.is_target(id));
            if !self.cfg.follow_nearest_first {
                return targets.next();
            }
            let slew = |id: &u64| self.slew_deg.get(id).copied().unwrap_or(f64::INFINITY);
            // min_by keeps the first (oldest) of equal slews.
            targets.min_by(|a, b| slew(a).total_cmp(&slew(b)))
        };
        pick(&mut self.follow_order.iter().copied()).or_else(|| pick(&mut self.provisional.keys().copied()))
    }

    /// The queued track still within its wait that `classify_order` names (split successors last with [`SplitSuccessorJobs::Last`]); the
    /// ones that waited too long are skipped.
    fn next_classify(&mut self, t_s: f64, ev: &mut Vec<ScheduleEvent>) -> Option<u64> {
        // The queue is in entry order: the expired ones are at its front.
        while let Some(p) = self.classify_queue.front().filter(|p| t_s - p.entered_s > self.cfg.classify_max_wait_s) {
            ev.push(ScheduleEvent::Skipped { kind: JobKind::Classify, track_id: p.track_id, t_s, reason: "waited too long: object has moved on" });
            self.classify_queue.pop_front();
        }
        let last = self.cfg.split_successor_jobs == SplitSuccessorJobs::Last;
        let eligible = |p: &Pending| !(last && self.split_successors.contains(&p.track_id));
        let chosen = match self.cfg.classify_order {
            ClassifyOrder::Oldest => self.classify_queue.iter().position(eligible),
            ClassifyOrder::Newest => self.classify_queue.iter().rposition(eligible),
            ClassifyOrder::Nearest => {
                let slew = |p: &Pending| self.slew_deg.get(&p.track_id).copied().unwrap_or(f64::INFINITY);
                // min_by keeps the first (oldest) of equal slews.
                self.classify_queue.iter().enumerate().filter(|(_, p)| eligible(p)).min_by(|a, b| slew(a.1).total_cmp(&slew(b.1))).map(|(k, _)| k)
            }
        };
        self.classify_queue.remove(chosen.unwrap_or(0)).map(|p| p.track_id)
    }

    /// Chooses the job for now by the policy (see the module docs).
    fn pick(&mut self, t_s: f64, ev: &mut Vec<ScheduleEvent>) {
        let follow = self.follow_candidate();
        let standby = self.standby_next.filter(|_| follow.is_none()).map(|n| n.0);
        match (self.job, self.cfg.policy) {
            (Job::Standby { track_id, .. }, policy) => {
                if let Some(f) = follow {
                    ev.push(ScheduleEvent::Finished { kind: JobKind::Standby, track_id, t_s, reason: "a follow target is ready" });
                    self.start(JobKind::Follow, f, t_s, "object of the target class", ev);
                } else if policy == SchedulePolicy::ClassifyFirst {
                    if let Some(next) = self.next_classify(t_s, ev) {
                        ev.push(ScheduleEvent::Finished { kind: JobKind::Standby, track_id, t_s, reason: "preempted by a classify job" });
                        self.start(JobKind::Classify, next, t_s, "object entered the region", ev);
                    }
                }
            }
            (Job::Follow { .. }, SchedulePolicy::FollowFirst) => {}
            (Job::Follow { track_id, .. }, SchedulePolicy::ClassifyFirst) => {
                if let Some(next) = self.next_classify(t_s, ev) {
                    ev.push(ScheduleEvent::Finished { kind: JobKind::Follow, track_id, t_s, reason: "preempted by a classify job" });
                    self.start(JobKind::Classify, next, t_s, "object entered the region", ev);
                }
            }
            (Job::Classify { track_id, .. }, SchedulePolicy::FollowFirst) => {
                if let Some(f) = follow {
                    ev.push(ScheduleEvent::Finished { kind: JobKind::Classify, track_id, t_s, reason: "preempted by a follow target" });
                    self.start(JobKind::Follow, f, t_s, "object of the target class", ev);
                } else if let Some(s) = standby {
                    ev.push(ScheduleEvent::Finished { kind: JobKind::Classify, track_id, t_s, reason: "preempted by a standby for a likely follow target" });
                    self.start(JobKind::Standby, s, t_s, STANDBY_REASON, ev);
                }
            }
            (Job::Classify { .. }, SchedulePolicy::ClassifyFirst) => {}
            (Job::Idle, policy) => {
                let follow_now = policy == SchedulePolicy::FollowFirst || self.classify_queue.is_empty();
                if let (true, Some(f)) = (follow_now, follow) {
                    self.start(JobKind::Follow, f, t_s, "object of the target class", ev);
                } else if let (true, Some(s)) = (follow_now, standby) {
                    self.start(JobKind::Standby, s, t_s, STANDBY_REASON, ev);
                } else if let Some(c) = self.next_classify(t_s, ev) {
                    self.start(JobKind::Classify, c, t_s, "object entered the region", ev);
                } else if let Some(f) = follow {
                    self.start(JobKind::Follow, f, t_s, "object of the target class", ev);
                }
            }
        }
    }

    fn start(&mut self, kind: JobKind, track_id: u64, t_s: f64, reason: &'static str, ev: &mut Vec<ScheduleEvent>) {
        self.job = match kind {
            JobKind::Classify => Job::Classify { track_id, since_s: t_s },
            JobKind::Follow => Job::Follow { track_id, since_s: t_s, origin_track_id: track_id },
            JobKind::Standby => {
                self.standby_exit_s = self.standby_next.filter(|n| n.0 == track_id).map(|n| n.1);
                Job::Standby { track_id, since_s: t_s }
            }
        };
        ev.push(ScheduleEvent::Started { kind, track_id, t_s, reason });
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::geom::{Point2, Rect};
    use crate::omni::pipeline::OmniTrack;

    /// A confirmed track in the region at omni (5, 5), moving +x (also used by the PTZ loop's tests).
    pub(crate) fn track(id: u64) -> OmniTrack {
        OmniTrack::at_box(id, Rect::new(0.0, 0.0, 10.0, 10.0), Point2::new(1.0, 0.0))
    }

    fn entered(id: u64) -> OmniEvent {
        OmniEvent::EnteredRegion {
            track_id: id,
            frame: 0,
            theta_deg: 25.0,
            bbox: Rect::new(0.0, 0.0, 1.0, 1.0),
            centroid: Point2::new(0.0, 0.0),
            velocity: Point2::new(0.0, 0.0),
        }
    }

    fn frame(ids: &[u64], events: Vec<OmniEvent>) -> OmniFrame {
        OmniFrame { frame: 0, tracks: ids.iter().map(|&i| track(i)).collect(), events }
    }

    fn classified(id: u64, c: ObjectClass) -> OmniEvent {
        OmniEvent::Classified { track_id: id, frame: 0, class: Some(c), votes: [0; 4] }
    }

    #[test]
    fn the_next_follow_target_is_the_nearest_one_or_the_oldest() {
        let run = |nearest: bool| {
            let cfg = SchedulerConfig { target_class: Some(ObjectClass::Pedestrian), classify_enabled: false, follow_nearest_first: nearest, follow_handover_s: 0.0, ..Default::default() };
            let mut s = Scheduler::new(cfg).unwrap();
            s.set_slew_deg(BTreeMap::from([(4, 120.0), (5, 3.0), (6, 40.0)]));
            let peds = vec![classified(4, ObjectClass::Pedestrian), classified(5, ObjectClass::Pedestrian), classified(6, ObjectClass::Pedestrian)];
            s.on_omni(0.0, &frame(&[4, 5, 6], peds));
            let first = s.job().track_id();
            // The first target's track ends: the next is chosen among the others.
            let rest: Vec<u64> = [4, 5, 6].into_iter().filter(|&id| Some(id) != first).collect();
            s.on_omni(0.04, &frame(&rest, vec![]));
            (first, s.job().track_id())
        };
        assert_eq!(run(true), (Some(5), Some(6)));
        assert_eq!(run(false), (Some(4), Some(5)));
    }

    #[test]
    fn a_dropped_follow_target_is_not_followed_again_and_the_next_is_taken() {
        let cfg = SchedulerConfig { target_class: Some(ObjectClass::Pedestrian), classify_enabled: false, follow_handover_s: 0.0, ..Default::default() };
        let mut s = Scheduler::new(cfg).unwrap();
        s.on_omni(0.0, &frame(&[4, 5], vec![classified(4, ObjectClass::Pedestrian), classified(5, ObjectClass::Pedestrian)]));
        assert!(matches!(s.job(), Job::Follow { track_id: 4, .. }));
        let ev = s.drop_follow_target(4, 1.0, "moved like a car");
        assert!(matches!(ev[0], ScheduleEvent::Finished { kind: JobKind::Follow, track_id: 4, reason: "moved like a car", .. }), "{ev:?}");
        assert!(matches!(s.job(), Job::Follow { track_id: 5, .. }), "the next candidate");
        // Once 5 is gone, 4 (still live, still labelled pedestrian) is not taken back.
        s.on_omni(2.0, &frame(&[4], Vec::new()));
        assert_eq!(s.job(), Job::Idle);
        // Dropping a track that is not followed only excludes it.
        assert!(s.drop_follow_target(9, 3.0, "x").is_empty());
    }

    /// A confirmed track at omni (x, 100), walking +x at 1 px/frame.
    fn walker(id: u64, x: f64) -> OmniTrack {
        OmniTrack::at_box(id, Rect::new(x - 5.0, 95.0, 10.0, 10.0), Point2::new(1.0, 0.0))
    }

    fn lost(id: u64) -> OmniEvent {
        OmniEvent::Lost { track_id: id, frame: 0, class: None }
    }

    fn tracks(t: Vec<OmniTrack>, events: Vec<OmniEvent>) -> OmniFrame {
        OmniFrame { frame: 0, tracks: t, events }
    }

    #[test]
    fn a_new_track_on_a_lost_follow_targets_object_takes_the_follow_over() {
        let cfg = SchedulerConfig { target_class: Some(ObjectClass::Pedestrian), classify_enabled: false, ..Default::default() };
        let mut s = Scheduler::new(cfg).unwrap();
        s.on_omni(0.0, &tracks(vec![walker(4, 100.0), walker(5, 120.0)], vec![classified(4, ObjectClass::Pedestrian)]));
        s.on_omni(0.04, &tracks(vec![walker(4, 101.0), walker(5, 121.0)], Vec::new()));
        // 4 is lost (merged with 5, say): the follow waits on it, it does not end.
        let ev = s.on_omni(0.08, &tracks(vec![walker(5, 122.0)], vec![lost(4)]));
        assert!(ev.is_empty(), "{ev:?}");
        assert!(matches!(s.job(), Job::Follow { track_id: 4, .. }));
        // Track 5, alive when 4 was last seen and close by, is the object 4 merged with, not a
        // successor; a new track far from where 4 would be is not one either.
        s.on_omni(0.12, &tracks(vec![walker(5, 123.0), walker(6, 300.0)], Vec::new()));
        assert!(matches!(s.job(), Job::Follow { track_id: 4, .. }));
        // A new track near 4's predicted position (101 + 3 frames) takes over; the follow keeps
        // its start and its origin.
        let ev = s.on_omni(0.16, &tracks(vec![walker(5, 124.0), walker(6, 301.0), walker(7, 110.0)], Vec::new()));
        assert!(matches!(ev[0], ScheduleEvent::Finished { kind: JobKind::Follow, track_id: 4, .. }), "{ev:?}");
        assert!(matches!(ev[1], ScheduleEvent::Started { kind: JobKind::Follow, track_id: 7, .. }), "{ev:?}");
        assert_eq!(s.job(), Job::Follow { track_id: 7, since_s: 0.0, origin_track_id: 4 });
        // What the dashboard reads ("follow #7 (took over from #4)").
        let json = serde_json::to_value(s.job()).unwrap();
        assert_eq!((&json["mode"], &json["track_id"], &json["origin_track_id"]), (&serde_json::json!("follow"), &serde_json::json!(7), &serde_json::json!(4)));
        // The successor carries the target class until its own is decided: another class ends it.
        s.on_omni(0.20, &tracks(vec![walker(7, 111.0)], Vec::new()));
        assert!(matches!(s.job(), Job::Follow { track_id: 7, .. }));
        s.on_omni(0.24, &tracks(vec![walker(7, 112.0)], vec![classified(7, ObjectClass::Car)]));
        assert_eq!(s.job(), Job::Idle);
    }

    #[test]
    fn a_track_split_at_a_turn_ends_its_follow_and_its_successor_gets_no_job_and_no_follow() {
        let cfg = SchedulerConfig { target_class: Some(ObjectClass::Pedestrian), ..Default::default() };
        let mut s = Scheduler::new(cfg).unwrap();
        s.on_omni(0.0, &tracks(vec![walker(4, 100.0)], vec![classified(4, ObjectClass::Pedestrian)]));
        assert!(matches!(s.job(), Job::Follow { track_id: 4, .. }));
        // The tracker split 4 (it had turned round onto another walker) and started 7 on that
        // walker, right where 4 was: the follow ends at once, without waiting for a successor.
        let split = OmniEvent::Split { track_id: 4, frame: 0, successor: Some(7) };
        let ev = s.on_omni(0.04, &tracks(vec![walker(7, 101.0)], vec![split, lost(4)]));
        assert!(matches!(ev[0], ScheduleEvent::Finished { kind: JobKind::Follow, track_id: 4, reason: "the track turned round: it switched to an object coming the other way", .. }), "{ev:?}");
        assert_eq!(s.job(), Job::Idle);
        // 7 enters the region: its object entered under another track, so no classify job.
        let ev = s.on_omni(0.08, &tracks(vec![walker(7, 102.0), walker(8, 300.0)], vec![entered(7), entered(8)]));
        assert!(matches!(ev[0], ScheduleEvent::Skipped { kind: JobKind::Classify, track_id: 7, .. }), "{ev:?}");
        assert!(matches!(s.job(), Job::Classify { track_id: 8, .. }), "{:?}", s.job());
        // Queued like any other, or after the others.
        for (jobs, first) in [(SplitSuccessorJobs::Queue, 7), (SplitSuccessorJobs::Last, 8)] {
            let mut s = Scheduler::new(SchedulerConfig { split_successor_jobs: jobs, target_class: None, ..cfg }).unwrap();
            let split = OmniEvent::Split { track_id: 4, frame: 0, successor: Some(7) };
            s.on_omni(0.0, &tracks(vec![walker(7, 101.0), walker(8, 300.0)], vec![split, entered(7), entered(8)]));
            assert_eq!(s.job().track_id(), Some(first), "{jobs:?}");
        }
    }

    #[test]
    fn a_follow_whose_track_turned_round_goes_on_with_a_track_moving_the_walkers_way() {
        use ObjectClass::Pedestrian;
        let at = |id: u64, x: f64, vx: f64| OmniTrack::at_box(id, Rect::new(x - 5.0, 95.0, 10.0, 10.0), Point2::new(vx, 0.0));
        // The tracker split the track (`split`), or the PTZ loop's follow guard saw the turn.
        for split in [true, false] {
            let cfg = SchedulerConfig { target_class: Some(Pedestrian), classify_enabled: false, follow_turn_handover_s: 1.0, ..Default::default() };
            let mut s = Scheduler::new(cfg).unwrap();
            let t = |frame: u32| frame as f64 * 0.04;
            s.on_omni(0.0, &tracks(vec![at(4, 100.0, 1.0)], vec![classified(4, Pedestrian)]));
            // Track 4 walks +x at 1 px/frame for 24 frames, then is on a walker coming the other
            // way for 12: its walker would be at 124 + 12 = 136 at frame 36.
            let mut x = 100.0;
            for f in 1..=36 {
                let v = if f <= 24 { 1.0 } else { -1.0 };
                x += v;
                s.on_omni(t(f), &tracks(vec![at(4, x, v), at(6, 300.0, 1.0)], Vec::new()));
            }
            let ev = if split {
                let split = OmniEvent::Split { track_id: 4, frame: 37, successor: Some(7) };
                s.on_omni(t(37), &tracks(vec![at(7, 111.0, -1.0), at(9, 137.0, -1.0)], vec![split, lost(4)]))
            } else {
                let mut ev = s.follow_target_turned(4, t(37), "turned round");
                ev.extend(s.on_omni(t(37), &tracks(vec![at(4, 111.0, -1.0), at(9, 137.0, -1.0)], Vec::new())));
                ev
            };
            // Track 9 stands where the walker would be (137) but comes the other way: no successor.
            assert!(ev.is_empty(), "{ev:?}");
            assert!(s.awaiting_successor());
            // The camera is steered to where the walker should be, at its speed before the turn.
            let walker = s.turned_walker().unwrap();
            assert!((walker.centroid.x - 137.0).abs() < 1e-9 && (walker.centroid.y - 100.0).abs() < 1e-9, "{:?}", walker.centroid);
            assert_eq!((walker.velocity.x, walker.bbox.w), (1.0, 10.0));
            assert!(matches!(s.job(), Job::Follow { track_id: 4, .. }));
            // A new track at 139 going +x, 1 px from where the walker would be at frame 38, takes
            // over; track 6, right there too, was alive when the turn began: another object.
            let turned = if split { 7 } else { 4 };
            let ev = s.on_omni(t(38), &tracks(vec![at(turned, 110.0, -1.0), at(9, 136.0, -1.0), at(6, 138.0, 1.0), at(8, 139.0, 1.0)], Vec::new()));
            assert!(matches!(ev[0], ScheduleEvent::Finished { kind: JobKind::Follow, track_id: 4, reason: "the track turned round: handed over to a track on its walker", .. }), "{ev:?}");
            assert!(matches!(ev[1], ScheduleEvent::Started { kind: JobKind::Follow, track_id: 8, .. }), "{ev:?}");
            assert_eq!(s.job(), Job::Follow { track_id: 8, since_s: 0.0, origin_track_id: 4 });
            assert!(!s.awaiting_successor() && s.turned_walker().is_none());
        }
        // Nobody moving the walker's way within `follow_turn_handover_s`: the follow ends.
        let cfg = SchedulerConfig { target_class: Some(Pedestrian), classify_enabled: false, follow_turn_handover_s: 0.5, ..Default::default() };
        let mut s = Scheduler::new(cfg).unwrap();
        for f in 0..=36u32 {
            let v = if f <= 24 { 1.0 } else { -1.0 };
            s.on_omni(f as f64 * 0.04, &tracks(vec![at(4, 100.0 + v * f as f64, v)], if f == 0 { vec![classified(4, Pedestrian)] } else { Vec::new() }));
        }
        assert!(s.follow_target_turned(4, 1.5, "turned round").is_empty());
        s.on_omni(1.96, &tracks(vec![at(4, 80.0, -1.0)], Vec::new()));
        assert!(s.awaiting_successor(), "still looking at 0.46 s");
        let ev = s.on_omni(2.04, &tracks(vec![at(4, 79.0, -1.0)], Vec::new()));
        assert!(matches!(ev[0], ScheduleEvent::Finished { kind: JobKind::Follow, track_id: 4, reason: "the track turned round: it switched to an object coming the other way", .. }), "{ev:?}");
        assert_eq!(s.job(), Job::Idle, "and track 4 is not followed again");
        assert!(Scheduler::new(SchedulerConfig { follow_turn_handover_s: f64::NAN, ..Default::default() }).is_err());
    }

    #[test]
    fn a_lost_walker_is_not_handed_over_to_a_track_walking_the_other_way() {
        // Walker 4 goes +x at 1 px/frame and is lost; track 9 appears where it would be.
        for (min_cos, v, taken) in [(0.0, -1.0, false), (0.0, 1.0, true), (0.0, -0.05, true), (-1.0, -1.0, true)] {
            let cfg = SchedulerConfig { target_class: Some(ObjectClass::Pedestrian), classify_enabled: false, follow_handover_s: 1.0, follow_handover_min_cos: min_cos, ..Default::default() };
            let mut s = Scheduler::new(cfg).unwrap();
            s.on_omni(0.0, &tracks(vec![walker(4, 100.0)], vec![classified(4, ObjectClass::Pedestrian)]));
            s.on_omni(0.04, &tracks(Vec::new(), vec![lost(4)]));
            let successor = OmniTrack::at_box(9, Rect::new(97.0, 95.0, 10.0, 10.0), Point2::new(v, 0.0));
            let ev = s.on_omni(0.08, &tracks(vec![successor], Vec::new()));
            let took = matches!(s.job(), Job::Follow { track_id: 9, origin_track_id: 4, .. });
            assert_eq!(took, taken, "min cos {min_cos}, successor at {v} px/frame: {ev:?}");
            if !taken {
                assert!(s.awaiting_successor(), "still waiting for one going its way");
            }
        }
        assert!(Scheduler::new(SchedulerConfig { follow_handover_min_cos: 1.5, ..Default::default() }).is_err());
    }

    #[test]
    fn a_lost_follow_target_without_a_successor_ends_after_the_handover_time() {
        // Handover off, or a car target (no handover for cars): the follow ends with its track.
        for (class, handover_s) in [(ObjectClass::Pedestrian, 0.0), (ObjectClass::Car, 1.0), (ObjectClass::Pedestrian, 1.0)] {
            let cfg = SchedulerConfig { target_class: Some(class), classify_enabled: false, follow_handover_s: handover_s, ..Default::default() };
            let mut s = Scheduler::new(cfg).unwrap();
            s.on_omni(0.0, &tracks(vec![walker(4, 100.0)], vec![classified(4, class)]));
            let ev = s.on_omni(0.04, &tracks(Vec::new(), vec![lost(4)]));
            if handover_s == 0.0 || class == ObjectClass::Car {
                assert!(matches!(ev[0], ScheduleEvent::Finished { reason: "track lost", .. }), "{ev:?}");
                continue;
            }
            assert!(matches!(s.job(), Job::Follow { track_id: 4, .. }));
            s.on_omni(0.9, &tracks(Vec::new(), Vec::new()));
            assert!(matches!(s.job(), Job::Follow { track_id: 4, .. }), "still waiting at 0.86 s");
            let ev = s.on_omni(1.04, &tracks(Vec::new(), Vec::new()));
            assert!(matches!(ev[0], ScheduleEvent::Finished { kind: JobKind::Follow, track_id: 4, reason: "track lost", .. }), "{ev:?}");
            assert_eq!(s.job(), Job::Idle);
        }
    }

    #[test]
    fn classify_jobs_run_in_order_and_stale_ones_are_skipped() {
        let mut s = Scheduler::new(SchedulerConfig::default()).unwrap();
        s.on_omni(0.0, &frame(&[1, 2, 3], vec![entered(1), entered(2)]));
        assert_eq!(s.job(), Job::Classify { track_id: 1, since_s: 0.0 });
        s.on_omni(0.5, &frame(&[1, 2, 3], vec![entered(3)]));
        // Job 1 done at 2.0 s: job 2 (entered at 0.0) waited > 1.5 s and is skipped; 3 is served.
        let ev = s.classify_done(1, 2.0, "object crossed the view");
        assert!(ev.iter().any(|e| matches!(e, ScheduleEvent::Skipped { track_id: 2, .. })), "{ev:?}");
        assert_eq!(s.job(), Job::Classify { track_id: 3, since_s: 2.0 });
        // Time limit.
        let ev = s.on_omni(6.5, &frame(&[1, 2, 3], vec![]));
        assert!(ev.iter().any(|e| matches!(e, ScheduleEvent::Finished { track_id: 3, reason: "classify time limit", .. })));
        assert_eq!(s.job(), Job::Idle);
    }

    #[test]
    fn the_classify_order_names_the_next_queued_job() {
        for (order, second) in [(ClassifyOrder::Nearest, 3), (ClassifyOrder::Oldest, 2), (ClassifyOrder::Newest, 3)] {
            let mut s = Scheduler::new(SchedulerConfig { classify_order: order, ..Default::default() }).unwrap();
            s.set_slew_deg(BTreeMap::from([(1, 10.0), (2, 50.0), (3, 5.0)]));
            s.on_omni(0.0, &frame(&[1, 2, 3], vec![entered(1)]));
            s.on_omni(0.1, &frame(&[1, 2, 3], vec![entered(2), entered(3)]));
            assert_eq!(s.job().track_id(), Some(1), "the camera was free: 1 first");
            s.classify_done(1, 0.5, "object crossed the view");
            assert_eq!(s.job().track_id(), Some(second), "{order:?}");
        }
    }

    #[test]
    fn follow_first_preempts_classify_and_keeps_its_first_target() {
        // No handover: a lost target's follow ends at once (handovers have their own tests).
        let cfg = SchedulerConfig { target_class: Some(ObjectClass::Car), follow_handover_s: 0.0, ..Default::default() };
        let mut s = Scheduler::new(cfg).unwrap();
        s.on_omni(0.0, &frame(&[1, 2, 3], vec![entered(1)]));
        assert!(matches!(s.job(), Job::Classify { track_id: 1, .. }));
        s.on_omni(0.1, &frame(&[1, 2, 3], vec![classified(2, ObjectClass::Car)]));
        assert!(matches!(s.job(), Job::Follow { track_id: 2, .. }));
        s.on_omni(0.2, &frame(&[1, 2, 3], vec![classified(3, ObjectClass::Car)]));
        assert!(matches!(s.job(), Job::Follow { track_id: 2, .. }), "stays on the first target");
        // Track 2 vanishes → next candidate 3.
        let ev = s.on_omni(0.3, &frame(&[1, 3], vec![]));
        assert!(ev.iter().any(|e| matches!(e, ScheduleEvent::Finished { kind: JobKind::Follow, track_id: 2, .. })));
        assert!(matches!(s.job(), Job::Follow { track_id: 3, .. }));
        // Operator switches the target away: the follow ends.
        s.set_target_class(Some(ObjectClass::Van), 0.4);
        assert_eq!(s.job(), Job::Idle);
    }

    #[test]
    fn classify_first_interrupts_follow_and_resumes_it() {
        let cfg = SchedulerConfig { target_class: Some(ObjectClass::Pedestrian), policy: SchedulePolicy::ClassifyFirst, ..Default::default() };
        let mut s = Scheduler::new(cfg).unwrap();
        s.on_omni(0.0, &frame(&[5], vec![classified(5, ObjectClass::Pedestrian)]));
        assert!(matches!(s.job(), Job::Follow { track_id: 5, .. }));
        s.on_omni(0.1, &frame(&[5, 6], vec![entered(6)]));
        assert!(matches!(s.job(), Job::Classify { track_id: 6, .. }));
        s.classify_done(6, 1.0, "object crossed the view");
        assert!(matches!(s.job(), Job::Follow { track_id: 5, .. }));
        assert!(Scheduler::new(SchedulerConfig { classify_max_queue: 0, ..Default::default() }).is_err());
    }

    #[test]
    fn a_track_whose_votes_name_the_target_is_followed_before_its_class_is_final() {
        let cfg = SchedulerConfig { target_class: Some(ObjectClass::Car), follow_early_votes: 4, ..Default::default() };
        let mut s = Scheduler::new(cfg).unwrap();
        let with_votes = |id: u64, votes: [u32; 4]| OmniFrame { frame: 0, tracks: vec![OmniTrack { votes, ..track(id) }], events: vec![] };
        let car = ObjectClass::Car.index();
        let mut v = [0; 4];
        v[car] = 3;
        s.on_omni(0.0, &with_votes(7, v));
        assert_eq!(s.job(), Job::Idle, "3 votes are too few");
        v[car] = 4;
        v[ObjectClass::Van.index()] = 4;
        s.on_omni(0.1, &with_votes(7, v));
        assert_eq!(s.job(), Job::Idle, "no majority");
        v[car] = 8;
        s.on_omni(0.2, &with_votes(7, v));
        assert!(matches!(s.job(), Job::Follow { track_id: 7, .. }));
        // The final class is van: the follow ends.
        let f = OmniFrame { events: vec![classified(7, ObjectClass::Van)], ..with_votes(7, v) };
        let ev = s.on_omni(0.3, &f);
        assert!(ev.iter().any(|e| matches!(e, ScheduleEvent::Finished { kind: JobKind::Follow, track_id: 7, reason: "its class is no longer the target class", .. })), "{ev:?}");
        assert_eq!(s.job(), Job::Idle);
        // Off: only decided classes are followed.
        let mut s = Scheduler::new(SchedulerConfig { follow_early_votes: 0, ..cfg }).unwrap();
        let mut only_car = [0; 4];
        only_car[car] = 20;
        s.on_omni(0.0, &with_votes(7, only_car));
        assert_eq!(s.job(), Job::Idle);
        assert!(Scheduler::new(SchedulerConfig { follow_early_share: 0.5, ..Default::default() }).is_err());
    }

    #[test]
    fn a_likely_target_about_to_leave_the_region_is_waited_for_and_followed_once_decided() {
        let ped = ObjectClass::Pedestrian;
        let cfg = SchedulerConfig { target_class: Some(ped), follow_standby_s: 1.0, follow_standby_votes: 4, ..Default::default() };
        let mut s = Scheduler::new(cfg).unwrap();
        // Omni frames every 0.1 s; track 7 has `votes`, leaves the region in `exit` frames.
        let at = |id: u64, votes: [u32; 4], exit: Option<f64>, events: Vec<OmniEvent>| OmniFrame { frame: 0, tracks: vec![OmniTrack { votes, exit_frames: exit, ..track(id) }, track(3)], events };
        let mut v = [0; 4];
        v[ped.index()] = 5;
        s.on_omni(0.0, &at(7, v, Some(30.0), vec![entered(3)]));
        assert!(matches!(s.job(), Job::Classify { track_id: 3, .. }));
        s.on_omni(0.1, &at(7, v, Some(20.0), vec![]));
        assert!(matches!(s.job(), Job::Classify { track_id: 3, .. }), "2 s from its exit: not yet");
        let ev = s.on_omni(0.2, &at(7, v, Some(9.0), vec![]));
        assert!(matches!(s.job(), Job::Standby { track_id: 7, .. }), "{ev:?}");
        assert!(ev.iter().any(|e| matches!(e, ScheduleEvent::Finished { kind: JobKind::Classify, track_id: 3, reason: "preempted by a standby for a likely follow target", .. })));
        assert!((s.standby_exit_s().unwrap() - 0.9).abs() < 1e-9, "{:?}", s.standby_exit_s());
        // Decided as the target: the follow starts where the camera waits.
        let ev = s.on_omni(0.3, &at(7, v, None, vec![classified(7, ped)]));
        assert!(ev.iter().any(|e| matches!(e, ScheduleEvent::Finished { kind: JobKind::Standby, track_id: 7, reason: "its class was decided", .. })), "{ev:?}");
        assert!(matches!(s.job(), Job::Follow { track_id: 7, .. }));
        assert_eq!(s.standby_exit_s(), None);

        // Decided as another class: the standby ends and nothing is followed.
        let mut s = Scheduler::new(SchedulerConfig { classify_enabled: false, ..cfg }).unwrap();
        s.on_omni(0.0, &at(8, v, Some(5.0), vec![]));
        s.on_omni(0.1, &at(8, v, Some(4.0), vec![]));
        assert!(matches!(s.job(), Job::Standby { track_id: 8, .. }));
        s.on_omni(0.2, &at(8, v, None, vec![classified(8, ObjectClass::Car)]));
        assert_eq!(s.job(), Job::Idle);
        // Too few votes, no majority, or heading inwards: no standby.
        let mut few = [0; 4];
        few[ped.index()] = 3;
        let mut split = v;
        split[ObjectClass::Motorcycle.index()] = 5;
        for (votes, exit) in [(few, Some(4.0)), (split, Some(4.0)), (v, None)] {
            let mut s = Scheduler::new(SchedulerConfig { classify_enabled: false, ..cfg }).unwrap();
            s.on_omni(0.0, &at(9, votes, exit, vec![]));
            s.on_omni(0.1, &at(9, votes, exit, vec![]));
            assert_eq!(s.job(), Job::Idle, "{votes:?} {exit:?}");
        }
        // A standby whose track turns back into the region ends.
        let mut s = Scheduler::new(SchedulerConfig { classify_enabled: false, ..cfg }).unwrap();
        s.on_omni(0.0, &at(8, v, Some(5.0), vec![]));
        s.on_omni(0.1, &at(8, v, Some(4.0), vec![]));
        let ev = s.on_omni(0.2, &at(8, v, None, vec![]));
        assert!(ev.iter().any(|e| matches!(e, ScheduleEvent::Finished { kind: JobKind::Standby, reason: "it no longer heads out of the region", .. })), "{ev:?}");
        // Off.
        let mut s = Scheduler::new(SchedulerConfig { follow_standby_s: 0.0, classify_enabled: false, ..cfg }).unwrap();
        s.on_omni(0.0, &at(8, v, Some(5.0), vec![]));
        s.on_omni(0.1, &at(8, v, Some(4.0), vec![]));
        assert_eq!(s.job(), Job::Idle);
        assert!(Scheduler::new(SchedulerConfig { follow_standby_share: 0.5, ..cfg }).is_err());
        assert!(Scheduler::new(SchedulerConfig { follow_standby_s: -1.0, ..cfg }).is_err());
    }
}
