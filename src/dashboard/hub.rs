//! The channels between the camera loops (producers, `crate::app`) and the web server (readers).
//!
//! DESIGN §1: the latest snapshot of each loop sits in a `watch` (a reader that is slow simply
//! sees a newer value next time — it can never hold a loop back), events go through a bounded
//! `broadcast` (a lagging reader loses the oldest and is told so), and commands to the PTZ go
//! through a bounded `mpsc` to the one actor that owns the driver (a full queue is a 503 to the
//! operator, not a stalled request). [`hub`] makes both ends at once, so router tests can play the
//! loops' part without starting any thread.

use crate::class::ObjectClass;
use crate::driver::PtzPose;
use crate::geom::{Point2, Rect};
use crate::omni::pipeline::{OmniEvent, OmniTrack};
use crate::ptz::pipeline::PtzVotes;
use crate::ptz::scheduler::{Job, ScheduleEvent};
use axum::body::Bytes;
use serde::Serialize;
use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};
use std::sync::Arc;
use tokio::sync::{broadcast, mpsc, oneshot, watch};

/// Most classification records kept for the log.
pub const JOURNAL_RECORDS: usize = 500;
/// Most samples of the counts-over-time plot (one per [`COUNT_SAMPLE_S`]).
pub const JOURNAL_SAMPLES: usize = 360;
/// Seconds between two samples of the counts plot.
pub const COUNT_SAMPLE_S: f64 = 10.0;
/// Queue length of operator commands to the PTZ actor.
pub const COMMAND_QUEUE: usize = 16;
/// Capacity of the event broadcast (a slower SSE client skips the oldest).
pub const EVENT_QUEUE: usize = 256;
/// Most entries of the PTZ activity log (as many as the page lists).
pub const ACTIVITY_ENTRIES: usize = 60;

/// Fixed geometry of the omni view, for drawing the region overlay.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OmniGeometry {
    pub width: usize,
    pub height: usize,
    pub center: Point2,
    /// Image angle (0 = +x, 90 = +y) of θ = 0.
    pub road_normal_deg: f64,
    pub region_half_deg: f64,
    /// Radius of the fisheye image circle (px).
    pub circle_radius_px: f64,
}

/// Rate, latency and losses of one loop.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LoopHealth {
    /// Frames processed per second of wall time, over the last few seconds.
    pub fps: f64,
    pub frames: u64,
    /// Camera frames never processed because the loop was behind.
    pub dropped_frames: u64,
    pub errors: u64,
    /// Mean milliseconds per frame by stage, over the last window.
    pub stage_ms: BTreeMap<&'static str, f64>,
}

/// A live omni track as the dashboard shows it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrackView {
    #[serde(flatten)]
    pub track: OmniTrack,
    /// Ground-truth class of the object the track covers (simulated site only).
    pub truth: Option<ObjectClass>,
}

/// The omni loop after one frame.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct OmniSnapshot {
    pub frame: u64,
    pub t_s: f64,
    pub geometry: Option<OmniGeometry>,
    pub tracks: Vec<TrackView>,
    pub health: LoopHealth,
    /// The omni camera's link (source, up / down / reconnecting, counters).
    pub camera: crate::source::CameraHealth,
}

/// One classified object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ClassRecord {
    pub track_id: u64,
    pub frame: u64,
    pub t_s: f64,
    /// Omni class (`None` = UNKNOWN).
    pub omni: Option<ObjectClass>,
    pub votes: [u32; 4],
    /// PTZ-only and hybrid classes, filled when the PTZ loop classified the object.
    pub ptz_only: Option<ObjectClass>,
    pub hybrid: Option<ObjectClass>,
    /// The PTZ tally behind those answers (both SVMs' votes): the hybrid answer weighs the
    /// chosen SVM's votes against the omni `votes`, so an operator can see why they differ.
    pub ptz_votes: Option<PtzVotes>,
    /// Ground truth (simulated site only).
    pub truth: Option<ObjectClass>,
}

/// Objects counted per class (by their final omni class).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct ClassCounts {
    pub van: u64,
    pub car: u64,
    pub motorcycle: u64,
    pub pedestrian: u64,
    pub unknown: u64,
}

impl ClassCounts {
    pub fn add(&mut self, class: Option<ObjectClass>) {
        *self.slot(class) += 1;
    }

    pub fn get(&self, class: Option<ObjectClass>) -> u64 {
        match class {
            Some(ObjectClass::Van) => self.van,
            Some(ObjectClass::Car) => self.car,
            Some(ObjectClass::Motorcycle) => self.motorcycle,
            Some(ObjectClass::Pedestrian) => self.pedestrian,
            None => self.unknown,
        }
    }

    fn slot(&mut self, class: Option<ObjectClass>) -> &mut u64 {
        match class {
            Some(ObjectClass::Van) => &mut self.van,
            Some(ObjectClass::Car) => &mut self.car,
            Some(ObjectClass::Motorcycle) => &mut self.motorcycle,
            Some(ObjectClass::Pedestrian) => &mut self.pedestrian,
            None => &mut self.unknown,
        }
    }
}

/// Counts at one instant (for the plot).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CountSample {
    pub t_s: f64,
    pub counts: ClassCounts,
}

/// The classification log and counts; republished only when it changes.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Journal {
    /// Newest last, at most [`JOURNAL_RECORDS`].
    pub records: VecDeque<ClassRecord>,
    pub counts: ClassCounts,
    /// Newest last, at most [`JOURNAL_SAMPLES`].
    pub history: VecDeque<CountSample>,
}

impl Journal {
    pub fn push(&mut self, r: ClassRecord) {
        self.counts.add(r.omni);
        if self.records.len() == JOURNAL_RECORDS {
            self.records.pop_front();
        }
        self.records.push_back(r);
    }

    /// Adds the PTZ's answers (each only when given) to the newest record of `track_id`; false
    /// when the log has no record of it (yet).
    pub fn ptz_answer(&mut self, track_id: u64, ptz_only: Option<ObjectClass>, hybrid: Option<ObjectClass>, ptz_votes: Option<PtzVotes>) -> bool {
        let Some(r) = self.records.iter_mut().rev().find(|r| r.track_id == track_id) else { return false };
        r.ptz_only = ptz_only.or(r.ptz_only);
        r.hybrid = hybrid.or(r.hybrid);
        r.ptz_votes = ptz_votes.or(r.ptz_votes);
        true
    }

    /// Adds a plot sample if [`COUNT_SAMPLE_S`] passed since the last one; true if it did.
    pub fn sample(&mut self, t_s: f64) -> bool {
        if self.history.back().is_some_and(|s| t_s - s.t_s < COUNT_SAMPLE_S) {
            return false;
        }
        if self.history.len() == JOURNAL_SAMPLES {
            self.history.pop_front();
        }
        self.history.push_back(CountSample { t_s, counts: self.counts });
        true
    }
}

/// The PTZ's recent scheduling decisions and operator commands (the [`HubEvent::Schedule`] and
/// [`HubEvent::Command`] events, newest last), so a page opened while the camera is busy shows
/// what it serves and why instead of waiting for the next decision.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ActivityLog {
    pub entries: VecDeque<HubEvent>,
}

impl ActivityLog {
    /// Keeps `e` if it is a schedule event, a command or a track whose votes stopped (other
    /// events are not activity).
    pub fn push(&mut self, e: &HubEvent) {
        if !matches!(e, HubEvent::Schedule { .. } | HubEvent::Command { .. } | HubEvent::VotesStopped { .. }) {
            return;
        }
        if self.entries.len() == ACTIVITY_ENTRIES {
            self.entries.pop_front();
        }
        self.entries.push_back(e.clone());
    }
}

/// What the PTZ is doing, as one word for the dashboard.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PtzMode {
    Idle,
    Classify,
    Follow,
    /// Waiting where a likely follow target will leave the classification region.
    Standby,
    /// Holding an operator's point command.
    Manual,
}

/// An operator's command that the PTZ holds before scheduled jobs may move it again.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ManualHold {
    /// The omni pixel pointed at; `None` = sent home.
    pub point: Option<[f64; 2]>,
    pub until_s: f64,
}

/// The driver as the dashboard sees it.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct DriverView {
    pub name: String,
    /// False after a failed call until the next successful one.
    pub ok: bool,
    pub last_error: Option<String>,
    pub errors: u64,
}

/// The PTZ actor after one PTZ frame (or command).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PtzSnapshot {
    pub frame: u64,
    pub t_s: f64,
    pub driver: DriverView,
    pub pose: Option<PtzPose>,
    pub moving: bool,
    pub mode: PtzMode,
    pub job: Job,
    pub target_class: Option<ObjectClass>,
    pub follow_enabled: bool,
    pub zoom_follow: bool,
    pub classify_queue: Vec<u64>,
    pub manual: Option<ManualHold>,
    /// Newest last, the last few skipped jobs with their reasons.
    pub skipped: VecDeque<ScheduleEvent>,
    pub skipped_total: u64,
    pub moves: u64,
    /// "lut" or "sim_geometry": what turns omni pixels into pan/tilt.
    pub aim: &'static str,
    /// PTZ frame size (width, height) the blob box is in; `None` before the first frame.
    pub frame_size: Option<[usize; 2]>,
    /// Largest moving blob of the latest still PTZ frame (PTZ pixels); `None` while moving.
    pub blob: Option<Rect>,
    /// The PTZ loop's class of the served object (hybrid when the omni class is known, else
    /// PTZ-only); `None` until it classified a frame of the current job.
    pub ptz_class: Option<ObjectClass>,
    /// False: no LUT or no PTZ models, so the placeholder steering runs and nothing is
    /// classified by the PTZ.
    pub ptz_loop: bool,
    pub health: LoopHealth,
    /// A real PTZ's video link; `None` on the simulated site (the simulator renders the view).
    pub camera: Option<crate::source::CameraHealth>,
}

impl Default for PtzSnapshot {
    fn default() -> Self {
        Self {
            frame: 0,
            t_s: 0.0,
            driver: DriverView::default(),
            pose: None,
            moving: false,
            mode: PtzMode::Idle,
            job: Job::Idle,
            target_class: None,
            follow_enabled: false,
            zoom_follow: false,
            classify_queue: Vec::new(),
            manual: None,
            skipped: VecDeque::new(),
            skipped_total: 0,
            moves: 0,
            aim: "none",
            frame_size: None,
            blob: None,
            ptz_class: None,
            ptz_loop: false,
            health: LoopHealth::default(),
            camera: None,
        }
    }
}

/// Something that happened, pushed to every SSE client.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum HubEvent {
    OmniEvent { t_s: f64, event: OmniEvent },
    Classification { record: ClassRecord },
    /// The PTZ loop's answers for an object: PTZ-only (when its classify job ended) and hybrid
    /// (once the omni class is known too); either may come alone.
    /// `ptz_votes`: the tally they were decided on ([`ClassRecord::ptz_votes`]).
    PtzAnswer { track_id: u64, t_s: f64, ptz_only: Option<ObjectClass>, hybrid: Option<ObjectClass>, ptz_votes: Option<PtzVotes> },
    Schedule { event: ScheduleEvent },
    /// An operator command the PTZ actor carried out.
    Command { t_s: f64, command: PtzCommand },
    /// The PTZ loop stopped counting a track's votes: its ground speed changed by `speed_ratio`
    /// since its class was decided, so it is taken to be on another object.
    VotesStopped { track_id: u64, t_s: f64, speed_ratio: f64 },
}

/// Operator commands to the PTZ actor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "command", rename_all = "snake_case")]
pub enum PtzCommand {
    SetTarget { class: Option<ObjectClass> },
    SetFollow { enabled: bool },
    SetZoomFollow { enabled: bool },
    /// Point the PTZ at an omni pixel position.
    Point { x: f64, y: f64 },
    Home,
}

/// Why the PTZ actor refused a command.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CommandError {
    /// The pixel is outside the LUT / the visible ground.
    #[error("omni pixel ({x}, {y}) is not reachable by the PTZ")]
    Unreachable { x: f64, y: f64 },
    #[error("PTZ driver: {0}")]
    Driver(String),
}

/// A command with its reply channel.
#[derive(Debug)]
pub struct PtzRequest {
    pub command: PtzCommand,
    pub reply: oneshot::Sender<Result<PtzSnapshot, CommandError>>,
}

/// An encoded frame of a live stream.
#[derive(Debug, Clone, PartialEq)]
pub struct Jpeg {
    pub frame: u64,
    pub data: Bytes,
}

/// The two live streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Camera {
    Omni,
    Ptz,
}

impl Camera {
    pub fn name(self) -> &'static str {
        match self {
            Camera::Omni => "omni",
            Camera::Ptz => "ptz",
        }
    }
}

/// Counters no snapshot carries, shared by the loops and the server (atomics: written from many
/// threads, read by `/metrics`; one struct per running service, never a global).
#[derive(Debug, Default)]
pub struct Metrics {
    pub http_requests: AtomicU64,
    pub http_client_errors: AtomicU64,
    pub http_server_errors: AtomicU64,
    pub jpeg_encoded: [AtomicU64; 2],
    pub viewers: [AtomicI64; 2],
    pub sse_clients: AtomicI64,
    /// Omni frames the PTZ actor never saw (its queue was full).
    pub ptz_queue_dropped: AtomicU64,
}

impl Metrics {
    pub fn viewers(&self, cam: Camera) -> i64 {
        self.viewers[cam as usize].load(Ordering::Relaxed)
    }
}

/// Where the loops publish.
pub struct Publishers {
    pub omni: watch::Sender<Arc<OmniSnapshot>>,
    pub journal: watch::Sender<Arc<Journal>>,
    pub ptz: watch::Sender<Arc<PtzSnapshot>>,
    pub activity: watch::Sender<Arc<ActivityLog>>,
    pub omni_jpeg: watch::Sender<Option<Jpeg>>,
    pub ptz_jpeg: watch::Sender<Option<Jpeg>>,
    pub events: broadcast::Sender<HubEvent>,
    pub commands: mpsc::Receiver<PtzRequest>,
    pub metrics: Arc<Metrics>,
}

/// Static settings of the web side.
#[derive(Debug, Clone, PartialEq)]
pub struct WebSettings {
    pub recordings: PathBuf,
    pub token: Option<String>,
    pub max_body_bytes: usize,
}

/// What the web server reads: the router's state. Cheap to clone. Holds only receivers (and the
/// command sender), so once the loops drop their senders every stream ends by itself — that is
/// what lets a graceful shutdown finish while browsers are still connected.
#[derive(Clone)]
pub struct Hub {
    pub omni: watch::Receiver<Arc<OmniSnapshot>>,
    pub journal: watch::Receiver<Arc<Journal>>,
    pub ptz: watch::Receiver<Arc<PtzSnapshot>>,
    pub activity: watch::Receiver<Arc<ActivityLog>>,
    pub omni_jpeg: watch::Receiver<Option<Jpeg>>,
    pub ptz_jpeg: watch::Receiver<Option<Jpeg>>,
    events: Arc<broadcast::Receiver<HubEvent>>,
    pub commands: mpsc::Sender<PtzRequest>,
    pub metrics: Arc<Metrics>,
    pub web: Arc<WebSettings>,
}

impl Hub {
    /// A new receiver of events from now on.
    pub fn subscribe(&self) -> broadcast::Receiver<HubEvent> {
        self.events.resubscribe()
    }

    pub fn jpeg(&self, cam: Camera) -> watch::Receiver<Option<Jpeg>> {
        match cam {
            Camera::Omni => self.omni_jpeg.clone(),
            Camera::Ptz => self.ptz_jpeg.clone(),
        }
    }
}

/// Makes both ends of every channel.
pub fn hub(web: WebSettings) -> (Publishers, Hub) {
    let (omni_tx, omni) = watch::channel(Arc::new(OmniSnapshot::default()));
    let (journal_tx, journal) = watch::channel(Arc::new(Journal::default()));
    let (ptz_tx, ptz) = watch::channel(Arc::new(PtzSnapshot::default()));
    let (activity_tx, activity) = watch::channel(Arc::new(ActivityLog::default()));
    let (omni_jpeg_tx, omni_jpeg) = watch::channel(None);
    let (ptz_jpeg_tx, ptz_jpeg) = watch::channel(None);
    let (events_tx, events) = broadcast::channel(EVENT_QUEUE);
    let (cmd_tx, cmd_rx) = mpsc::channel(COMMAND_QUEUE);
    let metrics = Arc::new(Metrics::default());
    let publishers = Publishers {
        omni: omni_tx,
        journal: journal_tx,
        ptz: ptz_tx,
        activity: activity_tx,
        omni_jpeg: omni_jpeg_tx,
        ptz_jpeg: ptz_jpeg_tx,
        events: events_tx,
        commands: cmd_rx,
        metrics: Arc::clone(&metrics),
    };
    let hub = Hub {
        omni,
        journal,
        ptz,
        activity,
        omni_jpeg,
        ptz_jpeg,
        events: Arc::new(events),
        commands: cmd_tx,
        metrics,
        web: Arc::new(web),
    };
    (publishers, hub)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ptz::scheduler::JobKind;

    #[test]
    fn activity_log_keeps_the_newest_schedule_events_commands_and_stopped_votes_only() {
        let mut log = ActivityLog::default();
        log.push(&HubEvent::PtzAnswer { track_id: 1, t_s: 0.0, ptz_only: None, hybrid: None, ptz_votes: None });
        assert!(log.entries.is_empty(), "a PTZ answer is not activity");
        for k in 0..ACTIVITY_ENTRIES + 5 {
            let event = ScheduleEvent::Started { kind: JobKind::Classify, track_id: k as u64, t_s: k as f64, reason: "r" };
            log.push(&HubEvent::Schedule { event });
        }
        log.push(&HubEvent::VotesStopped { track_id: 3, t_s: 98.0, speed_ratio: 0.1 });
        log.push(&HubEvent::Command { t_s: 99.0, command: PtzCommand::Home });
        assert_eq!(log.entries.len(), ACTIVITY_ENTRIES);
        assert_eq!(log.entries[ACTIVITY_ENTRIES - 2], HubEvent::VotesStopped { track_id: 3, t_s: 98.0, speed_ratio: 0.1 });
        let first = ScheduleEvent::Started { kind: JobKind::Classify, track_id: 7, t_s: 7.0, reason: "r" };
        assert_eq!(log.entries.front(), Some(&HubEvent::Schedule { event: first }), "the oldest went first");
        assert_eq!(log.entries.back(), Some(&HubEvent::Command { t_s: 99.0, command: PtzCommand::Home }));
    }

    #[test]
    fn a_ptz_answer_fills_its_record_with_the_tally_and_keeps_what_it_had() {
        let mut j = Journal::default();
        assert!(!j.ptz_answer(5, Some(ObjectClass::Car), None, None), "no record yet");
        j.push(ClassRecord { track_id: 5, frame: 1, t_s: 0.0, omni: Some(ObjectClass::Van), votes: [44, 3, 0, 0], ptz_only: None, hybrid: None, ptz_votes: None, truth: None });
        let tally = PtzVotes { frames: 30, car_van_svm: [10, 20, 0, 0], ped_moto_svm: [0, 0, 30, 0], ..Default::default() };
        assert!(j.ptz_answer(5, Some(ObjectClass::Car), None, Some(tally)));
        assert!(j.ptz_answer(5, None, Some(ObjectClass::Van), None));
        let r = j.records.back().copied().unwrap();
        assert_eq!((r.ptz_only, r.hybrid, r.ptz_votes), (Some(ObjectClass::Car), Some(ObjectClass::Van), Some(tally)));
    }
}
