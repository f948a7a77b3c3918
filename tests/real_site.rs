//! The service with a real site's PTZ: the ONVIF driver (against the fault-injecting ONVIF peer of
//! `tests/onvif.rs`) and the PTZ camera's video from an HTTP MJPEG stream (the local camera of
//! `tests/sources.rs`). Operator commands reach the camera; a PTZ that refuses, goes away and
//! comes back on the same address is shown on the hub and in `/metrics`, and picked up again,
//! while both loops keep running.
//!
//! The peers are real sockets on the wall clock: waits are bounded polls of a few seconds.

use crate::onvif::{peer_calibration, Behaviour, FaultPeer};
use crate::sources::MjpegCamera;
use hybridcam::app::{App, Pacing, Site};
use hybridcam::classify::features::HwMode;
use hybridcam::config::{Config, PtzDriverKind, RawConfig, RawOnvif};
use hybridcam::dashboard::hub::{Hub, PtzCommand, PtzRequest, PtzSnapshot};
use hybridcam::sim::scenario::Scenario;
use std::path::Path;
use std::time::{Duration, Instant};

fn site() -> Site {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scenario = Scenario::load(&Scenario::default_path(), Some(3), &[]).unwrap();
    let model = hybridcam::omni::bench::synthetic_model(HwMode::ImageAxes).unwrap();
    let lut = hybridcam::mapping::lut::Lut::load(&root.join("lut/default.json")).unwrap();
    Site { scenario, model, lut: Some(lut), ptz_models: None }
}

fn config(dir: &Path, onvif_url: &str, ptz_source: &str) -> Config {
    let pw = dir.join("ptz.pw");
    std::fs::write(&pw, "p\n").unwrap();
    let mut raw = RawConfig::default();
    raw.site.recordings = Some(dir.join("recordings"));
    raw.ptz.target_class = None;
    raw.ptz.driver = Some(PtzDriverKind::Onvif);
    raw.ptz.source = Some(ptz_source.to_string());
    raw.ptz.width = Some(128);
    raw.ptz.height = Some(96);
    raw.ptz.manual_hold_s = Some(0.0);
    raw.ptz.onvif = Some(RawOnvif {
        url: Some(onvif_url.to_string()),
        user: Some("u".into()),
        password_file: Some(pw),
        timeout_s: Some(0.3),
        calibration: Some(peer_calibration()),
        ..Default::default()
    });
    Config::from_raw(raw, None).unwrap()
}

fn wait_ptz(hub: &Hub, secs: f64, what: &str, f: impl Fn(&PtzSnapshot) -> bool) -> PtzSnapshot {
    let t0 = Instant::now();
    loop {
        let s = hub.ptz.borrow().as_ref().clone();
        if f(&s) {
            return s;
        }
        assert!(t0.elapsed().as_secs_f64() < secs, "{what}: not within {secs} s; PTZ {s:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn command(hub: &Hub, command: PtzCommand) -> Result<PtzSnapshot, String> {
    let (reply, rx) = tokio::sync::oneshot::channel();
    hub.commands.blocking_send(PtzRequest { command, reply }).unwrap();
    rx.blocking_recv().unwrap().map_err(|e| e.to_string())
}

fn metric(hub: &Hub, line_start: &str) -> f64 {
    crate::sources::metric(&hybridcam::dashboard::metrics::render(hub), line_start)
}

#[test]
fn onvif_ptz_with_a_stream_survives_faults_and_comes_back() {
    let peer = FaultPeer::start(Behaviour::Normal);
    let cam = MjpegCamera::start();
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(dir.path(), &peer.url(), &cam.url());
    let app = App::start(&cfg, site(), Pacing::RealTime).unwrap();
    let hub = app.hub();

    // Connected: the peer's GetStatus pose (generic 0.25, 0.5) in degrees, and the stream is up.
    let s = wait_ptz(&hub, 10.0, "the PTZ connected with its stream", |s| {
        s.driver.ok && s.pose.is_some() && s.camera.as_ref().is_some_and(|c| c.state.is_up()) && s.frame_size == Some([128, 96])
    });
    assert!(s.driver.name.starts_with("onvif http://127.0.0.1:"), "{}", s.driver.name);
    let pose = s.pose.unwrap();
    assert!((pose.pan_deg - 42.5).abs() < 0.5 && (pose.tilt_deg - 0.0).abs() < 0.5, "{pose:?}");
    assert_eq!(metric(&hub, "hybridcam_camera_up{camera=\"ptz\"}"), 1.0);
    // An operator's "home" reaches the camera as an ONVIF command.
    command(&hub, PtzCommand::Home).unwrap();
    assert!(peer.seen.lock().unwrap().iter().any(|a| a == "GotoHomePosition" || a == "AbsoluteMove"), "{:?}", peer.seen.lock().unwrap());

    // The camera refuses: the command fails with the camera's reason, the hub and /metrics say so.
    peer.set(Behaviour::Fault);
    let err = command(&hub, PtzCommand::Home).unwrap_err();
    assert!(err.contains("InvalidPosition") || err.contains("rejected"), "{err}");
    let s = wait_ptz(&hub, 5.0, "the refusal on the hub", |s| !s.driver.ok);
    assert!(s.driver.last_error.as_deref().is_some_and(|e| e.contains("rejected")), "{:?}", s.driver);
    assert_eq!(metric(&hub, "hybridcam_ptz_driver_up"), 0.0);
    assert!(metric(&hub, "hybridcam_errors_total{source=\"ptz_driver\"}") >= 1.0);
    peer.set(Behaviour::Normal);
    wait_ptz(&hub, 5.0, "the driver ok again", |s| s.driver.ok);

    // The camera goes away (connection refused), then comes back on the same address.
    let addr = peer.shut_down();
    let s = wait_ptz(&hub, 5.0, "the PTZ down", |s| !s.driver.ok);
    assert!(s.driver.last_error.is_some());
    let omni_frames = hub.omni.borrow().health.frames;
    let peer = FaultPeer::restart(addr);
    wait_ptz(&hub, 10.0, "the PTZ reconnected", |s| s.driver.ok && s.pose.is_some());
    assert!(hub.omni.borrow().health.frames > omni_frames, "the omni loop kept running");
    command(&hub, PtzCommand::Home).unwrap();
    drop(peer);
    app.request_stop();
    let report = app.join().unwrap();
    assert!(report.omni_frames > 0 && report.ptz_frames > 0);
}
