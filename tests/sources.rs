//! Omni frame sources under faults: a file that ends (and loops), a file cut off mid-way, and an
//! HTTP MJPEG camera (a small local server on a free port) that drops, stalls and comes back; the
//! service keeps running and shows the camera's state in the hub and `/metrics`.
//!
//! The MJPEG tests wait on real sockets (bounded polls of a few seconds at most); everything else
//! runs without sleeping.

use hybridcam::app::{encode_jpeg, App, Pacing, Site};
use hybridcam::classify::features::HwMode;
use hybridcam::config::{Config, RawConfig, RawOmni};
use hybridcam::dashboard::hub::Hub;
use hybridcam::image::BgrImage;
use hybridcam::sim::scenario::Scenario;
use hybridcam::source::{
    Backoff, CameraHealth, CameraState, FileSource, FrameFit, FrameSource, Next, Shaper, SourceError, StreamSource,
};
use hybridcam::video::{Codec, VideoFileWriter};
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A frame with a bright square at a position that moves with `i` (so frames differ).
fn frame(i: usize, w: usize, h: usize) -> BgrImage {
    let mut im = BgrImage::new(w, h);
    for y in 0..h {
        for x in 0..w {
            im.set(x, y, [40, 60, 50]);
        }
    }
    let x0 = (i * 3) % (w - 8);
    for y in h / 3..h / 3 + 8 {
        for x in x0..x0 + 8 {
            im.set(x, y, [230, 230, 230]);
        }
    }
    im
}

fn write_avi(path: &Path, frames: usize) {
    let mut w = VideoFileWriter::create(path, 64, 48, 25.0, Codec::Mjpg).unwrap();
    for i in 0..frames {
        w.write(&frame(i, 64, 48)).unwrap();
    }
    w.finish().unwrap();
}

/// Reads until the source ends (or 1000 calls): the frames, and the errors met on the way.
fn drain(src: &mut dyn FrameSource) -> (Vec<(u64, f64)>, Vec<SourceError>) {
    let (mut frames, mut errors) = (Vec::new(), Vec::new());
    let mut out = BgrImage::new(0, 0);
    let mut want = 0;
    for _ in 0..1000 {
        match src.next_frame(want, &mut out) {
            Ok(Next::Frame(f)) => {
                assert_eq!((out.width, out.height), (96, 96), "frames come at the configured size");
                frames.push((f.index, f.t_s));
                want = f.index + 1;
            }
            Ok(Next::Ended) => break,
            Ok(Next::Waiting) => panic!("a file never waits"),
            Err(e) => errors.push(e),
        }
    }
    (frames, errors)
}

#[test]
fn file_source_ends_loops_and_skips() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("clip.avi");
    write_avi(&p, 20);
    let shaper = || Shaper::new(96, 96, FrameFit::Fit);

    let mut once = FileSource::open(&p, false, shaper()).unwrap();
    assert_eq!(once.clocked_fps(), Some(25.0));
    let (frames, errors) = drain(&mut once);
    assert!(errors.is_empty(), "{errors:?}");
    assert_eq!(frames.len(), 20);
    for (k, (i, t)) in frames.iter().enumerate() {
        assert_eq!(*i, k as u64);
        assert!((t - k as f64 / 25.0).abs() < 1e-6, "frame {k} at {t} s");
    }
    let h = once.health();
    assert!(matches!(&h.state, CameraState::Ended { reason } if reason.contains("20 frames")), "{h:?}");
    // Asking again after the end stays at the end.
    assert_eq!(once.next_frame(21, &mut BgrImage::new(0, 0)).unwrap(), Next::Ended);

    // Looping: indices and timestamps keep growing across the restarts.
    let mut looped = FileSource::open(&p, true, shaper()).unwrap();
    let mut out = BgrImage::new(0, 0);
    let mut last_t = -1.0;
    for k in 0..50u64 {
        let Next::Frame(f) = looped.next_frame(k, &mut out).unwrap() else { panic!("frame {k}") };
        assert_eq!(f.index, k);
        assert!(f.t_s > last_t, "frame {k}: {} after {last_t}", f.t_s);
        assert!((f.t_s - k as f64 / 25.0).abs() < 1e-6, "frame {k} at {}", f.t_s);
        last_t = f.t_s;
    }
    let h = looped.health();
    assert_eq!((h.loops, h.state.clone()), (2, CameraState::Up), "{h:?}");

    // A clocked source that is behind skips ahead to the frame that is due.
    let mut skip = FileSource::open(&p, false, shaper()).unwrap();
    let Next::Frame(f) = skip.next_frame(12, &mut out).unwrap() else { panic!() };
    assert_eq!(f.index, 12);
    assert!((f.t_s - 12.0 / 25.0).abs() < 1e-6);
}

#[test]
fn file_cut_off_mid_way_is_reported_then_ends_or_loops() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.avi");
    write_avi(&full, 60);
    let bytes = std::fs::read(&full).unwrap();
    let cut = dir.path().join("cut.avi");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();

    let mut src = FileSource::open(&cut, false, Shaper::new(96, 96, FrameFit::Fit)).unwrap();
    assert_eq!(src.expected_frames(), Some(60), "the AVI header still promises 60 frames");
    let (frames, errors) = drain(&mut src);
    assert!((10..55).contains(&frames.len()), "{} frames before the cut", frames.len());
    assert_eq!(errors.len(), 1, "{errors:?}");
    let e = errors[0].to_string();
    assert!(e.contains("cut.avi") && e.contains("60 frames") && e.contains("truncated"), "{e}");
    let h = src.health();
    assert_eq!(h.errors, 1);
    assert!(matches!(h.state, CameraState::Ended { .. }), "{h:?}");

    // Looping: the cut is reported once per pass and the frames go on.
    let mut src = FileSource::open(&cut, true, Shaper::new(96, 96, FrameFit::Fit)).unwrap();
    let mut out = BgrImage::new(0, 0);
    let (mut got, mut errs) = (0, 0);
    for k in 0..(2 * frames.len() as u64 + 5) {
        match src.next_frame(k, &mut out) {
            Ok(Next::Frame(_)) => got += 1,
            Err(SourceError::Truncated { .. }) => errs += 1,
            other => panic!("{other:?}"),
        }
    }
    assert!(got > frames.len() && errs >= 2, "{got} frames, {errs} errors");
    assert!(src.health().loops >= 2);
}

// ---- the service ----------------------------------------------------------------------------------

fn site() -> Site {
    let scenario = Scenario::load(&Scenario::default_path(), Some(3), &[]).unwrap();
    let model = hybridcam::omni::bench::synthetic_model(HwMode::ImageAxes).unwrap();
    Site { scenario, model, lut: None, ptz_models: None }
}

fn config(dir: &Path, omni: impl FnOnce(&mut RawOmni)) -> Config {
    let mut raw = RawConfig::default();
    raw.site.recordings = Some(dir.to_path_buf());
    raw.ptz.target_class = None;
    omni(&mut raw.omni);
    Config::from_raw(raw, None).unwrap()
}

/// Polls `f` on the hub's omni snapshot until it holds (at most `secs`).
fn wait_for(hub: &Hub, secs: f64, what: &str, f: impl Fn(&hybridcam::dashboard::hub::OmniSnapshot) -> bool) {
    let mut rx = hub.omni.clone();
    let deadline = Instant::now() + Duration::from_secs_f64(secs);
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    loop {
        if f(&rx.borrow_and_update()) {
            return;
        }
        let left = deadline.saturating_duration_since(Instant::now());
        assert!(!left.is_zero(), "timed out waiting for {what}: {:?}", rx.borrow().camera);
        let _ = rt.block_on(async { tokio::time::timeout(left.min(Duration::from_millis(200)), rx.changed()).await });
    }
}

pub fn metric(text: &str, line_start: &str) -> f64 {
    text.lines()
        .find_map(|l| l.strip_prefix(line_start).map(|v| v.trim().parse::<f64>().unwrap()))
        .unwrap_or_else(|| panic!("no {line_start} in\n{text}"))
}

/// A file that ends: the omni loop processes every frame, reports the end, and the service runs
/// on (the PTZ actor still answers; stopping is clean).
#[test]
fn service_keeps_running_after_the_file_ends() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("clip.avi");
    write_avi(&p, 15);
    let cfg = config(dir.path(), |o| {
        o.source = Some(p.to_str().unwrap().to_string());
        o.looping = Some(false);
    });
    let app = App::start(&cfg, site(), Pacing::Lockstep { frames: None }).unwrap();
    let hub = app.hub();
    wait_for(&hub, 20.0, "the end of the file", |s| matches!(s.camera.state, CameraState::Ended { .. }));
    let snap = hub.omni.borrow().clone();
    assert_eq!(snap.health.frames, 15);
    assert_eq!(snap.geometry.map(|g| (g.width, g.height)), Some((528, 480)), "the scenario's omni size");
    assert!(snap.tracks.iter().all(|t| t.truth.is_none()), "no ground truth off the simulator");
    let m = hybridcam::dashboard::metrics::render(&hub);
    assert_eq!(metric(&m, "hybridcam_camera_state{camera=\"omni\",state=\"ended\"}"), 1.0);
    assert_eq!(metric(&m, "hybridcam_camera_up{camera=\"omni\"}"), 0.0);
    // Still running: a command reaches the PTZ actor and is answered.
    let (tx, rx) = tokio::sync::oneshot::channel();
    let cmd = hybridcam::dashboard::hub::PtzRequest { command: hybridcam::dashboard::hub::PtzCommand::Home, reply: tx };
    hub.commands.try_send(cmd).unwrap();
    assert!(rx.blocking_recv().unwrap().is_ok());
    app.request_stop();
    let report = app.join().unwrap();
    assert_eq!(report.omni_frames, 15);
}

// ---- an HTTP MJPEG camera ---------------------------------------------------------------------------

pub const SERVE: u8 = 0;
/// Accept and close at once (a camera rebooting).
pub const REFUSE: u8 = 1;
/// Keep connections open but send nothing (a hung encoder).
const STALL: u8 = 2;

/// A camera serving `multipart/x-mixed-replace` JPEGs at ~25 fps on a free loopback port.
pub struct MjpegCamera {
    addr: SocketAddr,
    mode: Arc<AtomicU8>,
    stop: Arc<AtomicBool>,
}

impl MjpegCamera {
    pub fn start() -> Self {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        listener.set_nonblocking(true).unwrap();
        let addr = listener.local_addr().unwrap();
        let mode = Arc::new(AtomicU8::new(SERVE));
        let stop = Arc::new(AtomicBool::new(false));
        let jpegs: Arc<Vec<Vec<u8>>> = Arc::new((0..25).map(|i| encode_jpeg(&frame(i, 64, 48), 80, usize::MAX).unwrap()).collect());
        let (m, s) = (Arc::clone(&mode), Arc::clone(&stop));
        std::thread::spawn(move || {
            while !s.load(Ordering::Acquire) {
                match listener.accept() {
                    Ok((sock, _)) if m.load(Ordering::Acquire) == REFUSE => drop(sock),
                    Ok((sock, _)) => {
                        let (m, s, j) = (Arc::clone(&m), Arc::clone(&s), Arc::clone(&jpegs));
                        std::thread::spawn(move || {
                            let _ = serve(sock, &m, &s, &j);
                        });
                    }
                    // Real socket: poll the non-blocking listener.
                    Err(_) => std::thread::sleep(Duration::from_millis(10)),
                }
            }
        });
        Self { addr, mode, stop }
    }

    pub fn url(&self) -> String {
        format!("http://{}/video.mjpg", self.addr)
    }

    pub fn set(&self, mode: u8) {
        self.mode.store(mode, Ordering::Release);
    }
}

impl Drop for MjpegCamera {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
    }
}

/// One client: the multipart stream until the mode leaves SERVE (then the connection closes), or
/// an open but silent connection while it is STALL.
fn serve(mut sock: TcpStream, mode: &AtomicU8, stop: &AtomicBool, jpegs: &[Vec<u8>]) -> std::io::Result<()> {
    sock.set_nonblocking(false)?;
    sock.set_read_timeout(Some(Duration::from_secs(2)))?;
    let mut req = Vec::new();
    let mut buf = [0u8; 1024];
    while !req.windows(4).any(|w| w == b"\r\n\r\n") {
        let n = sock.read(&mut buf)?;
        if n == 0 {
            return Ok(());
        }
        req.extend_from_slice(&buf[..n]);
    }
    sock.write_all(b"HTTP/1.0 200 OK\r\nContent-Type: multipart/x-mixed-replace;boundary=hcframe\r\nCache-Control: no-cache\r\n\r\n")?;
    let mut i = 0;
    while !stop.load(Ordering::Acquire) {
        match mode.load(Ordering::Acquire) {
            SERVE => {
                let j = &jpegs[i % jpegs.len()];
                sock.write_all(format!("--hcframe\r\nContent-Type: image/jpeg\r\nContent-Length: {}\r\n\r\n", j.len()).as_bytes())?;
                sock.write_all(j)?;
                sock.write_all(b"\r\n")?;
                i += 1;
            }
            // Hold the connection, say nothing; a stalled client gives up by itself.
            STALL if i > 0 => {}
            _ => return Ok(()),
        }
        // Real socket: the camera's frame rate.
        std::thread::sleep(Duration::from_millis(40));
    }
    Ok(())
}

/// Polls the source for `secs` at most until `f` holds; counts the frames it delivered.
fn poll(src: &mut StreamSource, secs: f64, what: &str, f: impl Fn(&CameraHealth, u64) -> bool) -> u64 {
    let deadline = Instant::now() + Duration::from_secs_f64(secs);
    let mut out = BgrImage::new(0, 0);
    let mut frames = 0;
    loop {
        if let Ok(Next::Frame(_)) = src.next_frame(0, &mut out) {
            assert_eq!((out.width, out.height), (96, 96));
            frames += 1;
        }
        let h = src.health();
        if f(&h, frames) {
            return frames;
        }
        assert!(Instant::now() < deadline, "timed out waiting for {what}: {h:?}, {frames} frames");
    }
}

/// The stream source on its own: up, the camera drops (refuses), back, hangs (stall), back.
#[test]
fn mjpeg_camera_drops_stalls_and_comes_back() {
    let cam = MjpegCamera::start();
    let backoff = Backoff { initial_s: 0.1, max_s: 0.4, factor: 2.0 };
    let mut src = StreamSource::start(&cam.url(), 1.0, backoff, Shaper::new(96, 96, FrameFit::Fit)).unwrap();
    assert_eq!(src.clocked_fps(), None);
    poll(&mut src, 8.0, "first frames", |h, n| h.state.is_up() && n >= 5);

    cam.set(REFUSE);
    poll(&mut src, 5.0, "the drop", |h, _| matches!(h.state, CameraState::Reconnecting { attempt, .. } if attempt >= 2));
    cam.set(SERVE);
    poll(&mut src, 8.0, "the reconnect", |h, n| h.state.is_up() && h.reconnects == 1 && n >= 5);

    cam.set(STALL);
    let t0 = Instant::now();
    poll(&mut src, 5.0, "the stall", |h, _| matches!(h.state, CameraState::Down { .. } | CameraState::Reconnecting { .. }));
    assert!(t0.elapsed() >= Duration::from_millis(900), "down before the stall timeout: {:?}", t0.elapsed());
    // FFmpeg's read timeout (the stall timeout) ends the blocked read: the reader reconnects.
    poll(&mut src, 5.0, "the reader to give up on the stalled connection", |h, _| matches!(h.state, CameraState::Reconnecting { .. }));
    cam.set(SERVE);
    let h = src.health();
    poll(&mut src, 8.0, "frames after the stall", |h, n| h.state.is_up() && h.reconnects == 2 && n >= 5);
    assert!(h.errors >= 2, "{h:?}");
}

/// The service on a live camera that drops and returns: the omni loop keeps running, the hub
/// and `/metrics` show the camera down, then up with one reconnect, and frames flow again.
#[test]
fn service_shows_a_dropped_camera_and_recovers() {
    let cam = MjpegCamera::start();
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(dir.path(), |o| {
        o.source = Some(cam.url());
        o.stall_timeout_s = Some(1.0);
        o.reconnect.initial_s = Some(0.1);
        o.reconnect.max_s = Some(0.4);
    });
    let app = App::start(&cfg, site(), Pacing::RealTime).unwrap();
    let hub = app.hub();
    wait_for(&hub, 8.0, "frames", |s| s.camera.state.is_up() && s.health.frames >= 10);
    assert!(hub.omni.borrow().camera.source.starts_with("http://127.0.0.1:"));
    cam.set(REFUSE);
    wait_for(&hub, 5.0, "the camera down", |s| !s.camera.state.is_up());
    let m = hybridcam::dashboard::metrics::render(&hub);
    assert_eq!(metric(&m, "hybridcam_camera_up{camera=\"omni\"}"), 0.0);
    let frames_down = hub.omni.borrow().health.frames;
    cam.set(SERVE);
    wait_for(&hub, 8.0, "the camera back", |s| s.camera.state.is_up() && s.camera.reconnects == 1 && s.health.frames >= frames_down + 10);
    let m = hybridcam::dashboard::metrics::render(&hub);
    assert_eq!(metric(&m, "hybridcam_camera_up{camera=\"omni\"}"), 1.0);
    assert_eq!(metric(&m, "hybridcam_camera_reconnects_total{camera=\"omni\"}"), 1.0);
    assert!(metric(&m, "hybridcam_errors_total{source=\"omni_camera\"}") >= 1.0);
    app.request_stop();
    app.join().unwrap();
}

/// `serve` refuses an omni source or PTZ driver it cannot use, naming the key or the file, before
/// it serves anything.
#[test]
fn serve_rejects_bad_sources_and_an_onvif_ptz_without_its_stream() {
    let dir = tempfile::tempdir().unwrap();
    let serve = |extra: &[&str]| {
        let mut args = vec!["serve", "--bind", "127.0.0.1:0"];
        args.extend_from_slice(extra);
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_hybridcam")).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        err
    };
    let missing = dir.path().join("nope.avi");
    let e = serve(&["--omni-source", missing.to_str().unwrap()]);
    assert!(e.contains("nope.avi") && e.contains("no such file"), "{e}");
    let e = serve(&["--omni-source", "ftp://cam/x"]);
    assert!(e.contains("omni.source") && e.contains("ftp"), "{e}");
    let cfg = dir.path().join("site.toml");
    std::fs::write(
        &cfg,
        "[ptz]\ndriver = \"onvif\"\n[ptz.onvif]\nurl = \"http://127.0.0.1:9/onvif/device_service\"\n\
         [ptz.onvif.calibration]\npan_min_deg = -170\npan_max_deg = 170\ntilt_min_deg = -90\ntilt_max_deg = 10\nzoom_max = 12\n",
    )
    .unwrap();
    let e = serve(&["--config", cfg.to_str().unwrap()]);
    assert!(e.contains("ptz.source") && e.contains("onvif"), "{e}");
}
