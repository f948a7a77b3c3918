//! The running service: starts the camera loops on their own threads, the JPEG encoders and the
//! web server, and owns shutdown (DESIGN §1).
//!
//! Threads (all CPU-bound work stays off the async executor):
//! - **omni** — the pacer. On the simulated site it owns one [`Simulator`] and renders the omni
//!   camera; at [`Pacing::RealTime`] the simulated time follows the wall clock (frames it could not
//!   render in time are stepped over and counted as dropped), at [`Pacing::Lockstep`] it runs as
//!   fast as it can with no sleeping (tests). It runs the [`OmniPipeline`], matches tracks to the
//!   ground truth, keeps the classification [`Journal`], publishes an [`OmniSnapshot`] per frame and
//!   hands every omni result to the PTZ actor through a bounded queue it never waits on.
//! - **ptz** — the actor: the only owner of the [`PtzDriver`]. It runs the PTZ loop
//!   ([`PtzPipeline`]: scheduler, lead, zoom law, MOG2 + HOG/SVM), executes operator commands from
//!   the bounded `mpsc`, renders the PTZ camera from the driver's mechanics and publishes a
//!   [`PtzSnapshot`]; its PTZ-only and hybrid answers go to the hub as events and back to the
//!   omni thread, which owns the classification log. It has its *own* `Simulator` of the same scenario: the
//!   simulator is deterministic, so both copies hold the same world at the same frame index, and
//!   neither camera ever waits for a lock the other holds while rendering (two cameras, one world,
//!   no shared mutable state but the PTZ mechanics the driver shares with the renderer).
//! - **omni-jpeg / ptz-jpeg** — encode the latest frame with OpenCV, only while someone watches and
//!   at most once per frame; a busy encoder makes the loop skip a frame, never wait.
//!
//! Without a LUT or without the PTZ models the actor falls back to placeholder steering
//! (`PtzActor::steer`, with a warning at start-up): it aims at the served track's centroid
//! through the LUT (or, on the simulated site without a LUT file, the simulator's own geometry — a
//! documented fallback that a real site does not have), zooms by the zoom law while following,
//! ends a classify job when its object leaves the region, and classifies nothing.

use crate::class::ObjectClass;
use crate::classify::knn::KnnModel;
use crate::classify::svm::PtzClassifier;
use crate::clock::SimClock;
use crate::config::{Config, OnvifConfig, PtzConfig, PtzDriverConfig};
use crate::dashboard::hub::{
    self, ActivityLog, Camera, ClassRecord, CommandError, DriverView, HubEvent, Jpeg, Journal, LoopHealth, ManualHold, Metrics,
    OmniGeometry, OmniSnapshot, PtzCommand, PtzMode, PtzRequest, PtzSnapshot, TrackView, WebSettings,
};
use crate::driver::sim::{DynamicsError, PtzMechanics, SimPtzDriver};
use crate::driver::{DriverError, PtzDriver, PtzPose};
use crate::geom::{Point2, Rect};
use crate::image::BgrImage;
use crate::lockstep::omni_config_for;
use crate::mapping::lut::{Lookup, Lut};
use crate::mapping::zoom::ZoomLaw;
use crate::omni::pipeline::{OmniError, OmniEvent, OmniFrame, OmniPipeline, StageTimes};
use crate::ptz::pipeline::{PtzEvent, PtzLoopConfig, PtzLoopError, PtzPipeline, PtzVotes};
use crate::ptz::scheduler::{Job, ScheduleEvent, Scheduler, SchedulerError};
use crate::sim::camera::{FisheyeCamera, PtzRig};
use crate::sim::scenario::Scenario;
use crate::sim::{SimError, Simulator};
use crate::record::{ClipEncoder, Recorder, RecorderMode, RecorderReport};
use crate::source::{self, FrameSource, Next, SimSource, SourceError, SourceSettings, SourceSpec};
use crate::driver::onvif::{OnvifDriver, OnvifOptions};
use crate::driver::reconnect::{Connect, Reconnecting};
use crate::driver::wsse::Credentials;
use crate::track::tracker::TrackState;
use axum::body::Bytes;
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self as std_mpsc, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use thiserror::Error;
use tokio::sync::{broadcast, mpsc, watch};

/// Omni results queued for the PTZ actor before the omni loop starts dropping them.
const PTZ_QUEUE: usize = 64;
/// PTZ answers queued for the omni thread's log (it drains them every frame).
const ANSWER_QUEUE: usize = 64;
/// PTZ answers kept for objects the log has no record of yet.
const PENDING_ANSWERS: usize = 256;
/// Skipped jobs shown on the dashboard.
const SKIPPED_SHOWN: usize = 8;
/// Longest clip of one followed target; a longer follow continues in a new clip.
const MAX_CLIP_S: f64 = 300.0;
/// Frames per health window (fps and stage latencies are means over it).
const HEALTH_WINDOW: u64 = 25;

/// Errors of starting or running the service.
#[derive(Debug, Error)]
pub enum AppError {
    #[error("simulated site: {0}")]
    Sim(#[from] SimError),
    #[error("omni loop: {0}")]
    Omni(#[from] OmniError),
    #[error("PTZ scheduler: {0}")]
    Scheduler(#[from] SchedulerError),
    #[error("PTZ loop: {0}")]
    PtzLoop(#[from] PtzLoopError),
    #[error("PTZ dynamics: {0}")]
    Dynamics(#[from] DynamicsError),
    #[error("PTZ driver at start-up: {0}")]
    Driver(#[from] DriverError),
    /// The configured PTZ driver cannot be made (not in this build, or its settings are unusable).
    #[error("PTZ driver: {0}")]
    PtzDriver(String),
    #[error("{0}")]
    Source(#[from] SourceError),
    #[error("thread {name}: {reason}")]
    Thread { name: &'static str, reason: String },
    #[error("web server on {addr}: {source}")]
    Bind {
        addr: std::net::SocketAddr,
        #[source]
        source: std::io::Error,
    },
    #[error("web server: {0}")]
    Serve(std::io::Error),
}

/// How simulated time advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// Simulated time follows the wall clock (the live service).
    RealTime,
    /// One frame after the other as fast as possible, no sleeping; stops after `frames` if given.
    Lockstep { frames: Option<u64> },
}

/// What the service runs on: the simulated site with its models.
pub struct Site {
    pub scenario: Scenario,
    pub model: KnnModel,
    /// `None`: point commands use the simulator's geometry.
    pub lut: Option<Lut>,
    /// H/W decider and SVMs of the PTZ loop. Without them (or without a LUT) the PTZ actor steers
    /// with a placeholder and classifies nothing.
    pub ptz_models: Option<PtzClassifier>,
}

/// The clip encoder, said once in the log so an installer knows why clips drop frames.
fn clip_encoder() -> ClipEncoder {
    let e = ClipEncoder::detect();
    match &e {
        ClipEncoder::Ffmpeg(p) => tracing::info!("clips of followed targets: H.264 through {}", p.display()),
        ClipEncoder::OpenCv => tracing::warn!("ffmpeg not found: clips are encoded by OpenCV, which drops frames at 25 fps"),
    }
    e
}

/// What [`App::join`] reports.
#[derive(Debug, Clone, PartialEq)]
pub struct ShutdownReport {
    pub omni_frames: u64,
    pub ptz_frames: u64,
    /// The PTZ accepted the home command on the way out.
    pub ptz_homed: bool,
    /// Clips of followed targets written (the last one finished on the way out) and lost.
    pub clips: RecorderReport,
}

/// A running service (without the web server: [`serve`] adds it).
pub struct App {
    hub: hub::Hub,
    stop: Arc<AtomicBool>,
    omni: Option<JoinHandle<Result<u64, AppError>>>,
    ptz: Option<JoinHandle<Result<PtzExit, AppError>>>,
    encoders: Vec<JoinHandle<()>>,
}

fn spawn<T: Send + 'static>(name: &'static str, f: impl FnOnce() -> T + Send + 'static) -> Result<JoinHandle<T>, AppError> {
    std::thread::Builder::new()
        .name(name.to_string())
        .spawn(f)
        .map_err(|e| AppError::Thread { name, reason: e.to_string() })
}

impl App {
    /// Starts the loops and encoders. Fails (before any thread starts) on an invalid scenario,
    /// model or scheduler configuration.
    pub fn start(cfg: &Config, site: Site, pacing: Pacing) -> Result<App, AppError> {
        let web = WebSettings {
            recordings: cfg.site.recordings.clone(),
            token: cfg.server.token.clone(),
            max_body_bytes: cfg.server.max_body_bytes,
        };
        let (p, hub) = hub::hub(web);
        let stop = Arc::new(AtomicBool::new(false));

        let omni_sim = Simulator::new(site.scenario.clone())?;
        let ptz_sim = Simulator::new(site.scenario)?;
        let o = &cfg.omni;
        let (omni_w, omni_h) = o.size.unwrap_or((omni_sim.scenario().omni.width as usize, omni_sim.scenario().omni.height as usize));
        let mut omni_cfg = match o.size {
            Some((w, h)) => crate::omni::pipeline::OmniConfig::for_size(w, h),
            None => omni_config_for(&omni_sim),
        };
        omni_cfg.center = o.center.unwrap_or(omni_cfg.center);
        omni_cfg.road_normal_deg = o.road_normal_deg.unwrap_or(omni_cfg.road_normal_deg);
        omni_cfg.region_half_deg = o.region_half_deg.unwrap_or(omni_cfg.region_half_deg);
        omni_cfg.abl.colour = o.colour;
        // Fail now, not on the thread, if the model or config is unusable.
        OmniPipeline::new(omni_cfg, &site.model)?;
        let scheduler = Scheduler::new(cfg.ptz.scheduler)?;
        let clock = SimClock::new(0.0);
        // The simulated PTZ renders its view from the driver's mechanics; a real one has a stream.
        let sim_driver = SimPtzDriver::builder(clock.clone())
            .dynamics(ptz_sim.scenario().ptz_dynamics())
            .home(ptz_sim.ptz_home())
            .build()?;
        let (driver, camera): (Box<dyn PtzDriver>, PtzCameraSpec) = match (&cfg.ptz.driver, &cfg.ptz.source) {
            (PtzDriverConfig::Onvif(o), Some(src)) => {
                if site.lut.is_none() {
                    return Err(AppError::PtzDriver("a real PTZ needs site.lut (the omni pixel → pan/tilt table of this site)".into()));
                }
                (make_ptz_driver(o)?, PtzCameraSpec::Live(src.clone()))
            }
            (PtzDriverConfig::Onvif(_), None) => return Err(AppError::PtzDriver("ptz.driver = \"onvif\" needs ptz.source".into())),
            (PtzDriverConfig::Sim, _) => {
                let mech = sim_driver.mechanics_handle();
                (Box::new(sim_driver), PtzCameraSpec::Sim(mech))
            }
        };
        let loop_cfg = PtzLoopConfig {
            scheduler: cfg.ptz.scheduler,
            fps: ptz_sim.fps(),
            follow_zoom: cfg.ptz.zoom_follow,
            hfov_1x_deg: cfg.ptz.hfov_deg.unwrap_or(ptz_sim.ptz_rig().hfov_deg),
            mount_height_m: match &cfg.ptz.driver {
                PtzDriverConfig::Sim => cfg.ptz.mount_height_m.or(Some(ptz_sim.ptz_rig().position.z)),
                PtzDriverConfig::Onvif(_) => cfg.ptz.mount_height_m,
            },
            zoom_max: driver.limits().zoom_max,
            vote_speed_ratio: cfg.ptz.vote_speed_ratio,
            hybrid_routing: cfg.ptz.hybrid_routing,
            // A real omni camera's image circle only when configured (else follows take the track as it is).
            omni_circle: match o.source.spec {
                SourceSpec::Sim => Some((omni_sim.omni_camera().center, omni_sim.omni_camera().circle_radius_px())),
                _ => o.circle_radius_px.map(|r| (omni_cfg.center, r)),
            },
            home: cfg.ptz.home.unwrap_or(ptz_sim.ptz_home()),
            ..Default::default()
        };
        // Open the real PTZ's stream now, so a bad source fails start-up with its name.
        let ptz_fps = ptz_sim.fps();
        let (pw, ph) = cfg.ptz.frame_size;
        let camera = match camera {
            PtzCameraSpec::Sim(mech) => PtzCamera::Sim(Box::new(SimPtzCamera { sim: ptz_sim, mech, buf: BgrImage::new(0, 0) })),
            PtzCameraSpec::Live(src) => {
                PtzCamera::Live { source: source::open(&src, pw, ph)?, buf: BgrImage::new(pw, ph), fps: ptz_fps, errors: 0 }
            }
        };
        let (mut lut, ptz_models) = (site.lut, site.ptz_models);
        match (lut.as_mut(), cfg.ptz.zoom_law) {
            (Some(l), Some(z)) => l.set_zoom_law(Some(z)),
            (None, Some(_)) => tracing::warn!("ptz.zoom_law needs a LUT (site.lut); using the simulated site's geometry and the paper's law"),
            _ => {}
        }
        match (&lut, &ptz_models) {
            // Fail now, not on the thread, if the loop cannot be built.
            (Some(l), Some(m)) => drop(PtzPipeline::new(loop_cfg, l, m)?),
            (l, _) => tracing::warn!(
                "PTZ loop disabled ({}): placeholder steering, no PTZ-only or hybrid classes",
                if l.is_none() { "no LUT" } else { "no PTZ models" }
            ),
        }
        let (answers_tx, answers_rx) = std_mpsc::sync_channel::<PtzAnswerMsg>(ANSWER_QUEUE);
        let mode = if matches!(pacing, Pacing::Lockstep { .. }) { RecorderMode::Lossless } else { RecorderMode::Live };
        // No recordings folder is no reason to stop watching the road: warn and carry on.
        let recorder = Recorder::start_with_budget(&cfg.site.recordings, ptz_fps, MAX_CLIP_S, mode, clip_encoder(), cfg.site.recordings_max_bytes)
            .map_err(|e| tracing::warn!("{e}: clips of followed targets are not recorded"))
            .ok();

        let (omni_enc_tx, omni_enc_rx) = std_mpsc::sync_channel::<(u64, BgrImage)>(1);
        let (ptz_enc_tx, ptz_enc_rx) = std_mpsc::sync_channel::<(u64, BgrImage)>(1);
        let (to_ptz, from_omni) = std_mpsc::sync_channel::<OmniMsg>(PTZ_QUEUE);
        let stream = cfg.stream.clone();
        let mut encoders = Vec::new();
        for (cam, rx, tx, max_w) in [
            (Camera::Omni, omni_enc_rx, p.omni_jpeg, usize::MAX),
            (Camera::Ptz, ptz_enc_rx, p.ptz_jpeg, stream.ptz_max_width),
        ] {
            let metrics = Arc::clone(&p.metrics);
            let q = stream.jpeg_quality;
            let name = if cam == Camera::Omni { "omni-jpeg" } else { "ptz-jpeg" };
            encoders.push(spawn(name, move || encoder(cam, rx, tx, q, max_w, &metrics))?);
        }

        let is_sim = o.source.spec == SourceSpec::Sim;
        let geometry = OmniGeometry {
            width: omni_w,
            height: omni_h,
            center: omni_cfg.center,
            road_normal_deg: omni_cfg.road_normal_deg,
            region_half_deg: omni_cfg.region_half_deg,
            circle_radius_px: if is_sim { omni_sim.omni_camera().circle_radius_px() } else { o.circle_radius_px.unwrap_or(omni_w.min(omni_h) as f64 / 2.0) },
        };
        // The simulated site's camera, or a file / network camera (resized to the omni size).
        let omni_source: Box<dyn FrameSource> = if is_sim {
            Box::new(SimSource::new(omni_sim))
        } else {
            tracing::info!("omni source: {} at {omni_w}x{omni_h} (other sizes: {:?})", o.source.spec.describe(), o.source.fit);
            source::open(&o.source, omni_w, omni_h)?
        };
        let omni_out = OmniOut {
            snapshot: p.omni,
            journal: p.journal,
            events: p.events.clone(),
            encoder: omni_enc_tx,
            to_ptz,
            answers: answers_rx,
            metrics: Arc::clone(&p.metrics),
        };
        let model = site.model;
        let stop_o = Arc::clone(&stop);
        let omni = spawn("omni", move || omni_loop(omni_source, &model, omni_cfg, geometry, pacing, &stop_o, omni_out))?;

        let commands = p.commands;
        let zoom_follow = cfg.ptz.zoom_follow;
        let ptz_cfg = cfg.ptz.clone();
        let (events, snapshot, activity_out, metrics) = (p.events, p.ptz, p.activity, Arc::clone(&p.metrics));
        let ptz = spawn("ptz", move || {
            let ptz_loop = match (&lut, &ptz_models) {
                (Some(l), Some(m)) => Some(PtzPipeline::new(loop_cfg, l, m)?),
                _ => None,
            };
            let aim = match (&lut, &camera) {
                (Some(lut), _) => Aim::Lut(lut),
                (None, PtzCamera::Sim(c)) => Aim::SimGeometry { omni: c.sim.omni_camera().clone(), rig: c.sim.ptz_rig().clone() },
                (None, PtzCamera::Live { .. }) => unreachable!("checked at start-up: a real PTZ has a LUT"),
            };
            let actor = PtzActor {
                lockstep: matches!(pacing, Pacing::Lockstep { .. }),
                driver,
                clock,
                camera,
                ptz_loop,
                scheduler,
                zoom_law: aim.zoom_law(),
                aim,
                cfg: ptz_cfg,
                zoom_follow,
                manual: None,
                tracks: Vec::new(),
                t_s: 0.0,
                frame: 0,
                skipped: VecDeque::new(),
                skipped_total: 0,
                moves: 0,
                commanded: None,
                last_job: Job::Idle,
                driver_view: DriverView { ok: true, ..Default::default() },
                status: None,
                ptz_class: None,
                health: HealthMeter::new(),
                events,
                activity: ActivityLog::default(),
                activity_out,
                answers: answers_tx,
                snapshot,
                encoder: ptz_enc_tx,
                metrics,
                recorder,
            };
            actor.run(from_omni, commands)
        })?;
        Ok(App { hub, stop, omni: Some(omni), ptz: Some(ptz), encoders })
    }

    /// The channels the web server reads.
    pub fn hub(&self) -> hub::Hub {
        self.hub.clone()
    }

    /// Asks the loops to stop (they finish their frame; the PTZ then goes home).
    pub fn request_stop(&self) {
        self.stop.store(true, Ordering::Release);
    }

    /// A handle that stops the loops from anywhere.
    pub fn stopper(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.stop)
    }

    /// Waits for the loops to end (after [`App::request_stop`], or at the end of a lockstep run).
    pub fn join(mut self) -> Result<ShutdownReport, AppError> {
        let joined = |name: &'static str| move |e: Box<dyn std::any::Any + Send>| AppError::Thread {
            name,
            reason: e.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| e.downcast_ref::<String>().cloned()).unwrap_or_else(|| "panicked".into()),
        };
        let omni_frames = match self.omni.take() {
            Some(h) => h.join().map_err(joined("omni"))??,
            None => 0,
        };
        let ptz = match self.ptz.take() {
            Some(h) => h.join().map_err(joined("ptz"))??,
            None => PtzExit { frames: 0, homed: false, clips: RecorderReport::default() },
        };
        for h in self.encoders.drain(..) {
            h.join().map_err(joined("encoder"))?;
        }
        Ok(ShutdownReport { omni_frames, ptz_frames: ptz.frames, ptz_homed: ptz.homed, clips: ptz.clips })
    }
}

impl Drop for App {
    fn drop(&mut self) {
        self.request_stop();
    }
}

/// Runs the whole service until `shutdown` resolves: loops, encoders and the web server on
/// `cfg.server.bind` (port 0 picks a free one; `on_bound` is told the address). Then stops the
/// loops, which ends every stream, lets the server drain, and homes the PTZ.
pub async fn serve(
    cfg: &Config,
    site: Site,
    pacing: Pacing,
    on_bound: impl FnOnce(std::net::SocketAddr),
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> Result<ShutdownReport, AppError> {
    let listener = tokio::net::TcpListener::bind(cfg.server.bind)
        .await
        .map_err(|source| AppError::Bind { addr: cfg.server.bind, source })?;
    let addr = listener.local_addr().map_err(|source| AppError::Bind { addr: cfg.server.bind, source })?;
    let app = App::start(cfg, site, pacing)?;
    let router = crate::dashboard::router(app.hub());
    on_bound(addr);
    let stopper = app.stopper();
    let (done_tx, done_rx) = tokio::sync::oneshot::channel::<()>();
    let graceful = async move {
        shutdown.await;
        tracing::info!("shutting down: stopping the loops, homing the PTZ");
        stopper.store(true, Ordering::Release);
        let _ = done_tx.send(());
    };
    let server = axum::serve(listener, router).with_graceful_shutdown(graceful);
    // Streams end once the loops are gone; a client that still holds a connection after that gets
    // 5 s before the server stops waiting for it.
    let result = tokio::select! {
        r = server => r.map_err(AppError::Serve),
        _ = async { let _ = done_rx.await; tokio::time::sleep(Duration::from_secs(5)).await } => Ok(()),
    };
    app.request_stop();
    let report = tokio::task::spawn_blocking(move || app.join())
        .await
        .map_err(|e| AppError::Thread { name: "join", reason: e.to_string() })??;
    result?;
    Ok(report)
}

/// Where the omni loop publishes.
struct OmniOut {
    snapshot: watch::Sender<Arc<OmniSnapshot>>,
    journal: watch::Sender<Arc<Journal>>,
    events: broadcast::Sender<HubEvent>,
    encoder: SyncSender<(u64, BgrImage)>,
    to_ptz: SyncSender<OmniMsg>,
    /// PTZ-only and hybrid answers for the log.
    answers: std_mpsc::Receiver<PtzAnswerMsg>,
    metrics: Arc<Metrics>,
}

/// The PTZ loop's answers for one object, for the omni thread's log.
#[derive(Debug, Clone, Copy)]
struct PtzAnswerMsg {
    track_id: u64,
    ptz_only: Option<ObjectClass>,
    hybrid: Option<ObjectClass>,
    votes: Option<PtzVotes>,
}

/// One omni result for the PTZ actor.
struct OmniMsg {
    frame: u64,
    t_s: f64,
    omni: OmniFrame,
}

/// Frames per second and mean stage times over a sliding window of frames.
struct HealthMeter {
    window_start: Instant,
    window_frames: u64,
    sums: BTreeMap<&'static str, u64>,
    health: LoopHealth,
}

impl HealthMeter {
    fn new() -> Self {
        Self { window_start: Instant::now(), window_frames: 0, sums: BTreeMap::new(), health: LoopHealth::default() }
    }

    /// Adds one processed frame with its stage times (ns).
    fn frame(&mut self, stages: &[(&'static str, u64)]) {
        for &(k, ns) in stages {
            *self.sums.entry(k).or_default() += ns;
        }
        self.window_frames += 1;
        self.health.frames += 1;
        if self.window_frames >= HEALTH_WINDOW {
            let secs = self.window_start.elapsed().as_secs_f64().max(1e-9);
            self.health.fps = self.window_frames as f64 / secs;
            let n = self.window_frames as f64;
            self.health.stage_ms = self.sums.iter().map(|(k, ns)| (*k, *ns as f64 / n / 1e6)).collect();
            self.sums.clear();
            self.window_frames = 0;
            self.window_start = Instant::now();
        }
    }
}

/// Per-stage deltas of the omni pipeline between two frames.
fn stage_deltas(now: &StageTimes, before: &StageTimes) -> [(&'static str, u64); 6] {
    [
        ("gray", now.gray_ns - before.gray_ns),
        ("abl", now.abl_ns - before.abl_ns),
        ("cleanup", now.cleanup_ns - before.cleanup_ns),
        ("blobs", now.blobs_ns - before.blobs_ns),
        ("tracker", now.tracker_ns - before.tracker_ns),
        ("classify", now.classify_ns - before.classify_ns),
    ]
}

/// Sleeps until `deadline` in short slices so a stop request is seen within 50 ms.
fn sleep_until(deadline: Instant, stop: &AtomicBool) {
    loop {
        let now = Instant::now();
        if now >= deadline || stop.load(Ordering::Acquire) {
            return;
        }
        std::thread::sleep((deadline - now).min(Duration::from_millis(50)));
    }
}

/// The ground-truth object a track box covers best (IoU ≥ 0.2).
fn truth_match(bbox: &Rect, objects: &[crate::sim::truth::ObjectTruth]) -> Option<ObjectClass> {
    objects
        .iter()
        .filter_map(|o| o.omni_bbox.map(|b| (bbox.iou(&b), o.class)))
        .filter(|(iou, _)| *iou >= 0.2)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, c)| c)
}

/// The ONVIF PTZ of a real site, behind [`Reconnecting`]: the service starts (and keeps running)
/// while the camera is unreachable and picks it up when it answers. The password is read here,
/// once, from where the config says it is.
fn make_ptz_driver(cfg: &OnvifConfig) -> Result<Box<dyn PtzDriver>, AppError> {
    let password = cfg.password(|v| std::env::var(v).ok()).map_err(|e| AppError::PtzDriver(e.to_string()))?;
    let credentials = match (&cfg.user, password) {
        (Some(u), Some(p)) => Some(Credentials::new(u.clone(), p.expose())),
        (Some(u), None) => Some(Credentials::new(u.clone(), "")),
        (None, _) => None,
    };
    let options = OnvifOptions { timeout: Duration::from_secs_f64(cfg.timeout_s), ..OnvifOptions::default() };
    let clock: Arc<dyn crate::clock::Clock> = Arc::new(crate::clock::SystemClock::new());
    let (url, calibration) = (cfg.url.clone(), cfg.calibration.clone());
    let limits = calibration.limits();
    let connect_clock = Arc::clone(&clock);
    let connect: Connect = Box::new(move || {
        let d = OnvifDriver::connect(&url, credentials.clone(), calibration.clone(), options.clone(), Arc::clone(&connect_clock))?;
        tracing::info!("PTZ connected: {}", d.name());
        Ok(Box::new(d) as Box<dyn PtzDriver>)
    });
    let name = format!("onvif {}", crate::source::redact_url(&cfg.url));
    Ok(Box::new(Reconnecting::new(name, limits, clock, crate::source::Backoff { initial_s: 1.0, ..Default::default() }, connect)))
}

/// How long the omni loop waits before asking a source that has ended (or failed) again.
const SOURCE_RETRY: Duration = Duration::from_millis(100);

fn omni_loop(
    mut source: Box<dyn FrameSource>,
    model: &KnnModel,
    cfg: crate::omni::pipeline::OmniConfig,
    geometry: OmniGeometry,
    pacing: Pacing,
    stop: &AtomicBool,
    out: OmniOut,
) -> Result<u64, AppError> {
    let mut pipeline = OmniPipeline::new(cfg, model)?;
    // Clocked sources (simulator, files) are paced here; a live camera paces itself.
    let clocked = source.clocked_fps();
    let start = Instant::now();
    let mut img = BgrImage::new(0, 0);
    let mut next: u64 = 0;
    let mut dropped: u64 = 0;
    let mut errors: u64 = 0;
    let mut meter = HealthMeter::new();
    let mut journal = Journal::default();
    let mut truth_of: HashMap<u64, ObjectClass> = HashMap::new();
    // PTZ answers that came before the object's record (track ids grow: oldest first).
    let mut pending: BTreeMap<u64, PtzAnswerMsg> = BTreeMap::new();
    let mut processed = 0u64;
    let mut last = OmniSnapshot { geometry: Some(geometry), camera: source.health(), ..Default::default() };
    out.snapshot.send_replace(Arc::new(last.clone()));
    loop {
        if stop.load(Ordering::Acquire) {
            break;
        }
        match (pacing, clocked) {
            (Pacing::RealTime, Some(fps)) => {
                let due = (start.elapsed().as_secs_f64() * fps).floor() as u64;
                if due > next {
                    dropped += due - next;
                    next = due;
                } else {
                    sleep_until(start + Duration::from_secs_f64(next as f64 / fps), stop);
                }
            }
            (Pacing::Lockstep { frames: Some(n) }, _) if processed >= n => break,
            _ => {}
        }
        let t0 = Instant::now();
        let got = source.next_frame(next, &mut img);
        let render_ns = t0.elapsed().as_nanos() as u64;
        let info = match got {
            Ok(Next::Frame(info)) => info,
            other => {
                // No frame: keep the dashboard's view of the camera current, then ask again.
                let idle = match other {
                    Err(e) => {
                        errors += 1;
                        tracing::error!("omni frame {next}: {e}");
                        if clocked.is_some() {
                            next += 1;
                        }
                        clocked.is_none()
                    }
                    Ok(Next::Ended) => true,
                    _ => false,
                };
                let camera = source.health();
                if camera != last.camera || errors != last.health.errors {
                    if camera.state != last.camera.state {
                        tracing::info!("omni camera {}: {}", camera.source, camera.state.name());
                    }
                    last.camera = camera;
                    last.health.errors = errors;
                    out.snapshot.send_replace(Arc::new(last.clone()));
                }
                if idle {
                    sleep_until(Instant::now() + SOURCE_RETRY, stop);
                }
                continue;
            }
        };
        // Frames the source skipped to catch up with the clock, or a camera's late frames.
        dropped += info.index.saturating_sub(next);
        next = info.index;
        let t_s = info.t_s;
        let before = *pipeline.stage_times();
        let frame = match pipeline.process_bgr(&img) {
            Ok(f) => f.clone(),
            Err(e) => {
                errors += 1;
                tracing::error!("omni frame {next}: {e}");
                next += 1;
                continue;
            }
        };
        let t1 = Instant::now();
        let truth = source.truth();
        let mut tracks = Vec::with_capacity(frame.tracks.len());
        for t in &frame.tracks {
            if t.state != TrackState::Tentative && t.blob.is_some() {
                if let Some(c) = truth.as_ref().and_then(|truth| truth_match(&t.bbox, &truth.objects)) {
                    truth_of.insert(t.id, c);
                }
            }
            tracks.push(TrackView { track: *t, truth: truth_of.get(&t.id).copied() });
        }
        let mut journal_changed = journal.sample(t_s);
        for a in out.answers.try_iter() {
            if journal.ptz_answer(a.track_id, a.ptz_only, a.hybrid, a.votes) {
                journal_changed = true;
            } else {
                let slot = pending.entry(a.track_id).or_insert(PtzAnswerMsg { ptz_only: None, hybrid: None, votes: None, ..a });
                slot.ptz_only = a.ptz_only.or(slot.ptz_only);
                slot.hybrid = a.hybrid.or(slot.hybrid);
                slot.votes = a.votes.or(slot.votes);
                if pending.len() > PENDING_ANSWERS {
                    pending.pop_first();
                }
            }
        }
        for e in &frame.events {
            let _ = out.events.send(HubEvent::OmniEvent { t_s, event: *e });
            match *e {
                OmniEvent::Classified { track_id, frame, class, votes } => {
                    let ptz = pending.remove(&track_id);
                    let record = ClassRecord {
                        track_id,
                        frame,
                        t_s,
                        omni: class,
                        votes,
                        ptz_only: ptz.and_then(|a| a.ptz_only),
                        hybrid: ptz.and_then(|a| a.hybrid),
                        ptz_votes: ptz.and_then(|a| a.votes),
                        truth: truth_of.get(&track_id).copied(),
                    };
                    journal.push(record);
                    journal_changed = true;
                    let _ = out.events.send(HubEvent::Classification { record });
                }
                OmniEvent::Lost { track_id, .. } => {
                    truth_of.remove(&track_id);
                }
                OmniEvent::EnteredRegion { .. } | OmniEvent::Split { .. } => {}
            }
        }
        if journal_changed {
            out.journal.send_replace(Arc::new(journal.clone()));
        }
        if out.metrics.viewers(Camera::Omni) > 0 {
            // Full: the encoder is still busy with an earlier frame; this one is not shown.
            let _ = out.encoder.try_send((next, img.clone()));
        }
        let msg = OmniMsg { frame: next, t_s, omni: frame };
        let sent = if matches!(pacing, Pacing::Lockstep { .. }) {
            // Lockstep: wait for the PTZ actor rather than drop (see `PtzActor::lockstep`).
            out.to_ptz.send(msg).map_err(|e| TrySendError::Disconnected(e.0))
        } else {
            out.to_ptz.try_send(msg)
        };
        match sent {
            Ok(()) => {}
            Err(TrySendError::Full(_)) => {
                out.metrics.ptz_queue_dropped.fetch_add(1, Ordering::Relaxed);
            }
            Err(TrySendError::Disconnected(_)) => {
                return Err(AppError::Thread { name: "omni", reason: "the PTZ actor ended".into() })
            }
        }
        let mut stages = stage_deltas(pipeline.stage_times(), &before).to_vec();
        stages.push(("render", render_ns));
        stages.push(("publish", t1.elapsed().as_nanos() as u64));
        meter.frame(&stages);
        meter.health.dropped_frames = dropped;
        meter.health.errors = errors;
        last = OmniSnapshot { frame: next, t_s, geometry: Some(geometry), tracks, health: meter.health.clone(), camera: source.health() };
        out.snapshot.send_replace(Arc::new(last.clone()));
        processed += 1;
        next += 1;
    }
    Ok(processed)
}

/// Encodes frames for one stream while anyone watches.
fn encoder(
    cam: Camera,
    rx: std_mpsc::Receiver<(u64, BgrImage)>,
    tx: watch::Sender<Option<Jpeg>>,
    quality: i32,
    max_width: usize,
    metrics: &Metrics,
) {
    while let Ok((frame, img)) = rx.recv() {
        match encode_jpeg(&img, quality, max_width) {
            Ok(data) => {
                metrics.jpeg_encoded[cam as usize].fetch_add(1, Ordering::Relaxed);
                tx.send_replace(Some(Jpeg { frame, data: Bytes::from(data) }));
            }
            Err(e) => tracing::warn!("{} stream, frame {frame}: JPEG encoding failed: {e}", cam.name()),
        }
    }
}

/// JPEG of a BGR image, downscaled (area filter) to at most `max_width` pixels wide.
pub fn encode_jpeg(img: &BgrImage, quality: i32, max_width: usize) -> Result<Vec<u8>, opencv::Error> {
    use opencv::core::{Mat, Size, Vector};
    use opencv::prelude::*;
    let mat = crate::video::bgr_to_mat(img)?;
    let src = if img.width > max_width {
        let h = (img.height * max_width).div_ceil(img.width) as i32;
        let mut small = Mat::default();
        opencv::imgproc::resize(&mat, &mut small, Size::new(max_width as i32, h), 0.0, 0.0, opencv::imgproc::INTER_AREA)?;
        small
    } else {
        mat
    };
    let mut buf = Vector::<u8>::new();
    let params = Vector::<i32>::from_slice(&[opencv::imgcodecs::IMWRITE_JPEG_QUALITY, quality]);
    opencv::imgcodecs::imencode(".jpg", &src, &mut buf, &params)?;
    debug_assert!(!src.empty());
    Ok(buf.to_vec())
}

/// Omni pixel → PTZ pan/tilt.
enum Aim<'m> {
    Lut(&'m Lut),
    /// The simulated site's own cameras: the ground point under the pixel, aimed at by the rig.
    /// Only for the simulated site when no LUT file was built.
    SimGeometry { omni: FisheyeCamera, rig: PtzRig },
}

impl Aim<'_> {
    fn name(&self) -> &'static str {
        match self {
            Aim::Lut(_) => "lut",
            Aim::SimGeometry { .. } => "sim_geometry",
        }
    }

    fn pan_tilt(&self, p: Point2) -> Option<(f64, f64)> {
        match self {
            Aim::Lut(lut) => match lut.lookup(p) {
                Lookup::Reachable { pan_deg, tilt_deg, .. } => Some((pan_deg, tilt_deg)),
                Lookup::Unreachable => None,
            },
            Aim::SimGeometry { omni, rig } => omni.pixel_to_ground(p).map(|g| rig.aim(&g)),
        }
    }

    fn zoom_law(&self) -> ZoomLaw {
        match self {
            Aim::Lut(lut) => lut.zoom_law().copied().unwrap_or_else(ZoomLaw::paper_default),
            Aim::SimGeometry { .. } => ZoomLaw::paper_default(),
        }
    }
}

/// The simulated PTZ camera: its copy of the world and the driver's mechanics.
struct SimPtzCamera {
    sim: Simulator,
    mech: Arc<Mutex<PtzMechanics>>,
    buf: BgrImage,
}

impl SimPtzCamera {
    /// Renders the PTZ frame of omni frame `frame`.
    fn render(&mut self, frame: u64) -> &BgrImage {
        while self.sim.frame_index() < frame {
            self.sim.step();
        }
        let (open, close) = {
            let mut m = self.mech.lock().unwrap_or_else(|e| e.into_inner());
            self.sim.exposure_poses(&mut m)
        };
        self.sim.render_ptz(open, close, &mut self.buf);
        &self.buf
    }
}

/// How the PTZ's view is obtained, decided at start-up.
enum PtzCameraSpec {
    Sim(Arc<Mutex<PtzMechanics>>),
    Live(SourceSettings),
}

/// The PTZ camera's view.
enum PtzCamera {
    /// Boxed: the simulator is large next to a stream handle.
    Sim(Box<SimPtzCamera>),
    /// A real PTZ's video: at each omni frame its newest frame (the last one kept while the stream
    /// has nothing new or is down; the source reconnects by itself).
    Live { source: Box<dyn FrameSource>, buf: BgrImage, fps: f64, errors: u64 },
}

impl PtzCamera {
    /// The PTZ frame of omni frame `frame`.
    fn render(&mut self, frame: u64) -> &BgrImage {
        match self {
            PtzCamera::Sim(c) => c.render(frame),
            PtzCamera::Live { source, buf, errors, .. } => {
                if let Err(e) = source.next_frame(frame, buf) {
                    *errors += 1;
                    // One line per hundred failures: a camera that is down says so without flooding the log.
                    if *errors % 100 == 1 {
                        tracing::warn!("PTZ camera {}: {e}", source.describe());
                    }
                }
                buf
            }
        }
    }

    /// The frame last rendered.
    fn frame(&self) -> &BgrImage {
        match self {
            PtzCamera::Sim(c) => &c.buf,
            PtzCamera::Live { buf, .. } => buf,
        }
    }

    fn fps(&self) -> f64 {
        match self {
            PtzCamera::Sim(c) => c.sim.fps(),
            PtzCamera::Live { fps, .. } => *fps,
        }
    }
}

/// The PTZ actor: the one owner of the driver.
struct PtzActor<'m> {
    /// Lockstep pacing: every omni frame gets its PTZ frame (no catching up by skipping), so a
    /// lockstep run is the same whatever else the machine is doing.
    lockstep: bool,
    driver: Box<dyn PtzDriver>,
    /// The driver's clock: simulated time of the PTZ frame being handled.
    clock: SimClock,
    camera: PtzCamera,
    /// The PTZ loop; `None`: placeholder steering with `scheduler`.
    ptz_loop: Option<PtzPipeline<'m>>,
    scheduler: Scheduler,
    aim: Aim<'m>,
    zoom_law: ZoomLaw,
    cfg: PtzConfig,
    zoom_follow: bool,
    manual: Option<ManualHold>,
    /// Tracks of the latest omni frame.
    tracks: Vec<crate::omni::pipeline::OmniTrack>,
    t_s: f64,
    frame: u64,
    skipped: VecDeque<ScheduleEvent>,
    skipped_total: u64,
    moves: u64,
    /// Last pose sent and the job it was sent for.
    commanded: Option<(PtzPose, Job, f64)>,
    last_job: Job,
    driver_view: DriverView,
    status: Option<crate::driver::PtzStatus>,
    /// The PTZ loop's class of the object it serves, with that object's track id.
    ptz_class: Option<(u64, ObjectClass)>,
    health: HealthMeter,
    events: broadcast::Sender<HubEvent>,
    /// The recent schedule events and commands, republished when one is added.
    activity: ActivityLog,
    activity_out: watch::Sender<Arc<ActivityLog>>,
    answers: SyncSender<PtzAnswerMsg>,
    snapshot: watch::Sender<Arc<PtzSnapshot>>,
    encoder: SyncSender<(u64, BgrImage)>,
    metrics: Arc<Metrics>,
    /// Clips of followed targets; `None` when the recordings folder is unusable (logged at start).
    recorder: Option<Recorder>,
}

/// What the PTZ thread reports when it ends.
struct PtzExit {
    frames: u64,
    homed: bool,
    clips: RecorderReport,
}

impl PtzActor<'_> {
    fn run(mut self, omni: std_mpsc::Receiver<OmniMsg>, mut commands: mpsc::Receiver<PtzRequest>) -> Result<PtzExit, AppError> {
        self.publish();
        loop {
            while let Ok(req) = commands.try_recv() {
                let result = self.command(req.command);
                let _ = req.reply.send(result);
            }
            let first = match omni.recv_timeout(Duration::from_millis(20)) {
                Ok(m) => m,
                Err(RecvTimeoutError::Timeout) => continue,
                Err(RecvTimeoutError::Disconnected) => break,
            };
            let mut batch = vec![first];
            if !self.lockstep {
                batch.extend(omni.try_iter());
            }
            let dropped = batch.len() as u64 - 1;
            let Some(last) = batch.pop() else { continue };
            // Omni frames the PTZ could not keep up with: scheduled, not rendered.
            for m in &batch {
                self.set_time(m.t_s);
                self.observe(&m.omni);
            }
            self.set_time(last.t_s);
            self.frame = last.frame;
            self.health.health.dropped_frames += dropped;
            self.step(&last);
        }
        // Shutdown: the omni loop is gone. Answer queued commands, then go home.
        commands.close();
        while let Ok(req) = commands.try_recv() {
            let _ = req.reply.send(Err(CommandError::Driver("the service is shutting down".into())));
        }
        let homed = self.call(|d| d.home()).is_ok();
        self.publish();
        // Finish the clip being written: a stopped service leaves only complete, playable clips.
        let clips = match self.recorder.take() {
            Some(r) => r.finish().unwrap_or_else(|e| {
                tracing::error!("{e}");
                RecorderReport { clips: 0, failed: 1 }
            }),
            None => RecorderReport::default(),
        };
        Ok(PtzExit { frames: self.health.health.frames, homed, clips })
    }

    /// Hands the PTZ frame just rendered to the recorder: recorded while the PTZ follows a target
    /// (not while an operator holds it).
    fn record(&mut self) {
        if self.recorder.is_none() {
            return;
        }
        let following = match self.sched().job() {
            // One clip per follow: a handover to a new track on the object does not cut it.
            Job::Follow { track_id, origin_track_id, .. } if !self.manual_active() => {
                let class = self.tracks.iter().find(|t| t.id == track_id).and_then(|t| t.class);
                class.or(self.sched().config().target_class).map(|c| (origin_track_id, c))
            }
            _ => None,
        };
        if let Some(rec) = self.recorder.as_mut() {
            rec.frame(self.t_s, following, self.camera.frame());
        }
    }

    fn set_time(&mut self, t_s: f64) {
        self.t_s = t_s;
        self.clock.set(t_s);
    }

    /// An omni frame without a PTZ frame (the actor fell behind, or an operator holds the PTZ).
    fn observe(&mut self, omni: &OmniFrame) {
        match self.ptz_loop.as_mut() {
            Some(pl) => {
                let ev = pl.observe_omni(self.t_s, omni);
                self.ptz_events(ev);
            }
            None => {
                let ev = self.scheduler.on_omni(self.t_s, omni);
                self.schedule_events(ev);
            }
        }
    }

    /// One PTZ frame: steer, render, publish.
    fn step(&mut self, m: &OmniMsg) {
        if self.ptz_loop.is_some() {
            self.step_loop(m);
        } else {
            self.observe(&m.omni);
            self.tracks.clone_from(&m.omni.tracks);
            let t0 = Instant::now();
            self.steer();
            let t1 = Instant::now();
            let img = self.camera.render(m.frame);
            if self.metrics.viewers(Camera::Ptz) > 0 {
                let _ = self.encoder.try_send((m.frame, img.clone()));
            }
            self.record();
            let t2 = Instant::now();
            self.status = self.call(|d| d.status()).ok();
            self.health.frame(&[("steer", (t1 - t0).as_nanos() as u64), ("render", (t2 - t1).as_nanos() as u64)]);
        }
        self.publish();
    }

    /// One PTZ frame through the PTZ loop: the driver's status for this exposure, the frame
    /// rendered from the exposure's poses, then the loop (which steers). While an operator holds
    /// the camera the loop only schedules.
    fn step_loop(&mut self, m: &OmniMsg) {
        let t0 = Instant::now();
        self.tracks.clone_from(&m.omni.tracks);
        let status = self.driver.status();
        // A failed status call is reported by the loop (as a driver failure event).
        if status.is_ok() {
            self.driver_view.ok = true;
        }
        self.status = status.as_ref().ok().copied();
        let img = self.camera.render(m.frame);
        if self.metrics.viewers(Camera::Ptz) > 0 {
            let _ = self.encoder.try_send((m.frame, img.clone()));
        }
        self.record();
        let t1 = Instant::now();
        if self.manual_active() {
            self.observe(&m.omni);
            self.health.frame(&[("render", (t1 - t0).as_nanos() as u64)]);
            return;
        }
        self.manual = None;
        let Some(pl) = self.ptz_loop.as_mut() else { return };
        let target_before = pl.state().target;
        let result = pl.process(self.t_s, &m.omni, self.camera.frame(), status, self.driver.as_mut());
        let (events, classified) = match result {
            Ok(out) => (out.events.clone(), out.classified),
            Err(e) => {
                tracing::error!("PTZ frame {}: {e}", m.frame);
                self.health.health.errors += 1;
                (Vec::new(), None)
            }
        };
        let state = pl.state();
        if state.target.is_some() && state.target != target_before {
            self.moves += 1;
        }
        let served = state.job.track_id();
        if self.ptz_class.is_some_and(|(id, _)| Some(id) != served) {
            self.ptz_class = None;
        }
        if let (Some((_, a)), Some(id)) = (classified, served) {
            self.ptz_class = Some((id, a.hybrid.unwrap_or(a.ptz_only)));
        }
        self.ptz_events(events);
        self.health.frame(&[("render", (t1 - t0).as_nanos() as u64), ("ptz_loop", t1.elapsed().as_nanos() as u64)]);
    }

    /// Hands the PTZ loop's events on: schedule decisions and answers to the hub, answers to the
    /// omni thread's log, driver failures to the driver's health.
    fn ptz_events(&mut self, events: Vec<PtzEvent>) {
        for e in events {
            match e {
                PtzEvent::Schedule(ev) => self.schedule_events(vec![ev]),
                PtzEvent::PtzClassified { track_id, t_s, ptz_only, hybrid, votes } => self.answer(track_id, t_s, ptz_only, hybrid, votes),
                PtzEvent::HybridDecided { track_id, t_s, hybrid, votes, .. } => self.answer(track_id, t_s, None, hybrid, votes),
                PtzEvent::DriverFailed { error, .. } => self.driver_failed(error),
                PtzEvent::VotesStopped { track_id, t_s, speed_ratio } => {
                    self.send_activity(HubEvent::VotesStopped { track_id, t_s, speed_ratio });
                    self.activity_out.send_replace(Arc::new(self.activity.clone()));
                }
            }
        }
    }

    fn answer(&mut self, track_id: u64, t_s: f64, ptz_only: Option<ObjectClass>, hybrid: Option<ObjectClass>, votes: PtzVotes) {
        if ptz_only.is_none() && hybrid.is_none() {
            return;
        }
        let _ = self.events.send(HubEvent::PtzAnswer { track_id, t_s, ptz_only, hybrid, ptz_votes: Some(votes) });
        // Full: the omni thread is behind; the log misses this answer, the event stream has it.
        // Disconnected: the omni loop has ended (shutdown).
        let _ = self.answers.try_send(PtzAnswerMsg { track_id, ptz_only, hybrid, votes: Some(votes) });
    }

    /// Calls the driver, keeping the dashboard's view of its health.
    fn call<T>(&mut self, f: impl FnOnce(&mut dyn PtzDriver) -> Result<T, DriverError>) -> Result<T, DriverError> {
        let r = f(self.driver.as_mut());
        self.note(&r);
        r
    }

    /// Keeps the dashboard's view of the driver's health.
    fn note<T>(&mut self, r: &Result<T, DriverError>) {
        match r {
            Ok(_) => self.driver_view.ok = true,
            Err(e) => self.driver_failed(e.to_string()),
        }
    }

    fn driver_failed(&mut self, error: String) {
        tracing::warn!("{error}");
        self.driver_view.ok = false;
        self.driver_view.errors += 1;
        self.driver_view.last_error = Some(error);
        self.health.health.errors += 1;
    }

    fn move_to(&mut self, pose: PtzPose, job: Job) -> Result<(), DriverError> {
        let l = self.driver.limits();
        let pose = PtzPose { zoom: pose.zoom.clamp(l.zoom_min, l.zoom_max), ..pose };
        self.call(|d| d.move_absolute(pose))?;
        self.moves += 1;
        self.commanded = Some((pose, job, self.t_s));
        Ok(())
    }

    fn manual_active(&self) -> bool {
        self.manual.is_some_and(|m| self.t_s < m.until_s)
    }

    /// The seam for the PTZ loop: turns the scheduler's job into driver commands.
    fn steer(&mut self) {
        let job = self.scheduler.job();
        if self.manual_active() {
            self.last_job = job;
            return;
        }
        self.manual = None;
        let track = job.track_id().and_then(|id| self.tracks.iter().find(|t| t.id == id)).copied();
        match (job, track) {
            (Job::Classify { track_id, .. }, Some(t)) if !t.in_region => {
                let ev = self.scheduler.classify_done(track_id, self.t_s, "object left the region");
                self.schedule_events(ev);
            }
            (Job::Classify { .. } | Job::Follow { .. } | Job::Standby { .. }, Some(t)) => {
                let classify = matches!(job, Job::Classify { .. });
                let holds = !matches!(job, Job::Follow { .. });
                // A classify job aims once, ahead of the object (half a second of its omni motion),
                // and holds still, as a standby does where its object will leave the region; a
                // follow job re-aims whenever the camera has settled.
                let fresh = self.commanded.is_none_or(|(_, j, _)| j != job);
                let settled = !self.status.is_some_and(|s| s.moving);
                if !(fresh || (!holds && settled)) {
                    return;
                }
                let ahead = match job {
                    Job::Classify { .. } => 0.5 * self.camera.fps(),
                    Job::Standby { .. } => t.exit_frames.unwrap_or(0.0),
                    _ => 0.0,
                };
                let p = Point2::new(t.centroid.x + ahead * t.velocity.x, t.centroid.y + ahead * t.velocity.y);
                let Some((pan, tilt)) = self.aim.pan_tilt(p).or_else(|| self.aim.pan_tilt(t.centroid)) else { return };
                let area = t.bbox.area();
                let zoom = if classify {
                    (self.zoom_law.zoom(area) / 2.0).max(1.0)
                } else if self.zoom_follow {
                    self.zoom_law.zoom(area)
                } else {
                    1.0
                };
                let pose = PtzPose::new(pan, tilt, zoom);
                let same = self.commanded.is_some_and(|(c, j, _)| j == job && c.approx_eq(&pose, 0.5, 0.1));
                if !same {
                    let _ = self.move_to(pose, job);
                }
            }
            (Job::Idle, _) if self.last_job != Job::Idle => {
                let homed = self.call(|d| d.home()).is_ok();
                if homed {
                    self.moves += 1;
                    self.commanded = None;
                    self.schedule_events(vec![ScheduleEvent::WentHome { t_s: self.t_s }]);
                }
            }
            _ => {}
        }
        self.last_job = job;
    }

    fn schedule_events(&mut self, ev: Vec<ScheduleEvent>) {
        if ev.is_empty() {
            return;
        }
        for e in ev {
            if matches!(e, ScheduleEvent::Skipped { .. }) {
                self.skipped_total += 1;
                if self.skipped.len() == SKIPPED_SHOWN {
                    self.skipped.pop_front();
                }
                self.skipped.push_back(e.clone());
            }
            self.send_activity(HubEvent::Schedule { event: e });
        }
        self.activity_out.send_replace(Arc::new(self.activity.clone()));
    }

    /// Sends an activity event to the SSE clients and keeps it in the log (published by the caller).
    fn send_activity(&mut self, e: HubEvent) {
        self.activity.push(&e);
        let _ = self.events.send(e);
    }

    fn command(&mut self, c: PtzCommand) -> Result<PtzSnapshot, CommandError> {
        let t = self.t_s;
        match c {
            PtzCommand::SetTarget { class } => match self.ptz_loop.as_mut() {
                Some(pl) => {
                    let ev = pl.set_target_class(class, t);
                    self.ptz_events(ev);
                }
                None => {
                    let ev = self.scheduler.set_target_class(class, t);
                    self.schedule_events(ev);
                }
            },
            PtzCommand::SetFollow { enabled } => match self.ptz_loop.as_mut() {
                Some(pl) => {
                    let ev = pl.set_follow_enabled(enabled, t);
                    self.ptz_events(ev);
                }
                None => {
                    let ev = self.scheduler.set_follow_enabled(enabled, t);
                    self.schedule_events(ev);
                }
            },
            PtzCommand::SetZoomFollow { enabled } => {
                self.zoom_follow = enabled;
                if let Some(pl) = self.ptz_loop.as_mut() {
                    pl.set_follow_zoom(enabled);
                }
            }
            PtzCommand::Point { x, y } => {
                let (pan, tilt) = self.aim.pan_tilt(Point2::new(x, y)).ok_or(CommandError::Unreachable { x, y })?;
                self.move_to(PtzPose::new(pan, tilt, self.cfg.point_zoom), Job::Idle)
                    .map_err(|e| CommandError::Driver(e.to_string()))?;
                self.manual = Some(ManualHold { point: Some([x, y]), until_s: t + self.cfg.manual_hold_s });
                if let Some(pl) = self.ptz_loop.as_mut() {
                    pl.release_aim();
                }
            }
            PtzCommand::Home => {
                self.call(|d| d.home()).map_err(|e| CommandError::Driver(e.to_string()))?;
                self.moves += 1;
                self.commanded = None;
                self.manual = Some(ManualHold { point: None, until_s: t + self.cfg.manual_hold_s });
                if let Some(pl) = self.ptz_loop.as_mut() {
                    pl.release_aim();
                }
            }
        }
        self.send_activity(HubEvent::Command { t_s: t, command: c });
        self.activity_out.send_replace(Arc::new(self.activity.clone()));
        self.status = self.call(|d| d.status()).ok();
        Ok(self.publish())
    }

    /// The scheduler in charge: the PTZ loop's, or the placeholder's.
    fn sched(&self) -> &Scheduler {
        self.ptz_loop.as_ref().map_or(&self.scheduler, |pl| pl.scheduler())
    }

    fn publish(&mut self) -> PtzSnapshot {
        let job = self.sched().job();
        let mode = if self.manual_active() {
            PtzMode::Manual
        } else {
            match job {
                Job::Idle => PtzMode::Idle,
                Job::Classify { .. } => PtzMode::Classify,
                Job::Follow { .. } => PtzMode::Follow,
                Job::Standby { .. } => PtzMode::Standby,
            }
        };
        let cfg = self.sched().config();
        let moving = self.status.is_some_and(|s| s.moving);
        let buf = self.camera.frame();
        let blob = self.ptz_loop.as_ref().and_then(|pl| pl.state().last_blob).filter(|_| !moving && job != Job::Idle);
        let snap = PtzSnapshot {
            frame: self.frame,
            t_s: self.t_s,
            driver: DriverView { name: self.driver.name().to_string(), ..self.driver_view.clone() },
            pose: self.status.map(|s| s.pose),
            moving: self.status.is_some_and(|s| s.moving),
            mode,
            job,
            target_class: cfg.target_class,
            follow_enabled: cfg.follow_enabled,
            zoom_follow: self.zoom_follow,
            classify_queue: self.sched().classify_queue(),
            manual: self.manual.filter(|_| self.manual_active()),
            skipped: self.skipped.clone(),
            skipped_total: self.skipped_total,
            moves: self.moves,
            aim: self.aim.name(),
            frame_size: (buf.width > 0).then_some([buf.width, buf.height]),
            blob,
            ptz_class: self.ptz_class.filter(|(id, _)| job.track_id() == Some(*id)).map(|(_, c)| c),
            ptz_loop: self.ptz_loop.is_some(),
            health: self.health.health.clone(),
            camera: match &self.camera {
                PtzCamera::Sim(_) => None,
                PtzCamera::Live { source, .. } => Some(source.health()),
            },
        };
        self.snapshot.send_replace(Arc::new(snap.clone()));
        snap
    }
}
