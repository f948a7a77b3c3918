//! The service: router tests with `oneshot` for every endpoint, good and bad requests (as axum's
//! `testing` example), against a hub whose loops are played by the test; and one run of the real
//! app on the simulated site in lockstep (no sleeping).

use axum::body::{Body, Bytes};
use axum::http::{header, Request, StatusCode};
use axum::Router;
use futures_util::StreamExt;
use hybridcam::app::{App, Pacing, Site};
use hybridcam::class::ObjectClass;
use hybridcam::classify::features::HwMode;
use hybridcam::config::{Config, RawConfig};
use hybridcam::dashboard::hub::{
    self, ClassRecord, CommandError, HubEvent, Jpeg, Journal, OmniGeometry, OmniSnapshot, PtzCommand, PtzSnapshot,
    Publishers, WebSettings,
};
use hybridcam::dashboard::router;
use hybridcam::geom::Point2;
use hybridcam::sim::scenario::Scenario;
use serde_json::{json, Value};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tower::ServiceExt;

const TOKEN: &str = "test-token-0123456789";

/// A router on a hub whose PTZ actor is a task that records commands and answers them; omni
/// pixels with x ≥ 500 are "unreachable".
struct Fixture {
    router: Router,
    publishers: Publishers,
    commands: Arc<Mutex<Vec<PtzCommand>>>,
    _dir: tempfile::TempDir,
}

fn fixture(token: Option<&str>) -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("recordings");
    std::fs::create_dir(&rec).unwrap();
    std::fs::write(rec.join("follow_0001_car.mp4"), b"not really a video").unwrap();
    std::fs::write(
        rec.join("follow_0001_car.json"),
        r#"{"video":"follow_0001_car.mp4","track_id":12,"class":"car","start_s":1.0,"end_s":4.5,"started_unix_s":0,
            "frames":88,"dropped_frames":0,"width":1024,"height":768,"fps":25.0,"end_reason":"follow ended"}"#,
    )
    .unwrap();
    // Half-written clips are hidden; sidecars are not listed as recordings of their own.
    std::fs::write(rec.join(".part-follow_0002_van.webm"), b"half").unwrap();
    std::fs::write(dir.path().join("secret.txt"), b"outside").unwrap();
    let web = WebSettings { recordings: rec, token: token.map(String::from), max_body_bytes: 1024 };
    let (mut publishers, hub) = hub::hub(web);
    let geometry = OmniGeometry {
        width: 528,
        height: 480,
        center: Point2::new(264.0, 240.0),
        road_normal_deg: 90.0,
        region_half_deg: 30.0,
        circle_radius_px: 226.0,
    };
    publishers.omni.send_replace(Arc::new(OmniSnapshot { frame: 7, t_s: 0.28, geometry: Some(geometry), ..Default::default() }));
    let mut rx = std::mem::replace(&mut publishers.commands, tokio::sync::mpsc::channel(1).1);
    let commands = Arc::new(Mutex::new(Vec::new()));
    let seen = Arc::clone(&commands);
    tokio::spawn(async move {
        let mut snap = PtzSnapshot::default();
        while let Some(req) = rx.recv().await {
            seen.lock().unwrap().push(req.command);
            let r = match req.command {
                PtzCommand::Point { x, y } if x >= 500.0 => Err(CommandError::Unreachable { x, y }),
                PtzCommand::SetTarget { class } => {
                    snap.target_class = class;
                    Ok(snap.clone())
                }
                PtzCommand::SetFollow { enabled } => {
                    snap.follow_enabled = enabled;
                    Ok(snap.clone())
                }
                _ => Ok(snap.clone()),
            };
            let _ = req.reply.send(r);
        }
    });
    Fixture { router: router(hub), publishers, commands, _dir: dir }
}

fn get(uri: &str) -> Request<Body> {
    Request::get(uri).body(Body::empty()).unwrap()
}

fn post_json(uri: &str, body: &str) -> Request<Body> {
    Request::post(uri).header(header::CONTENT_TYPE, "application/json").body(Body::from(body.to_string())).unwrap()
}

async fn call(r: &Router, req: Request<Body>) -> (StatusCode, String) {
    let resp = r.clone().oneshot(req).await.unwrap();
    let status = resp.status();
    let body = axum::body::to_bytes(resp.into_body(), 1 << 20).await.unwrap();
    (status, String::from_utf8_lossy(&body).into_owned())
}

async fn call_json(r: &Router, req: Request<Body>) -> (StatusCode, Value) {
    let (s, text) = call(r, req).await;
    (s, serde_json::from_str(&text).unwrap_or_else(|e| panic!("not JSON ({e}): {text}")))
}

/// A 4xx with a JSON `error` message.
async fn assert_error(r: &Router, req: Request<Body>, want: StatusCode) -> String {
    let (s, v) = call_json(r, req).await;
    assert_eq!(s, want, "{v}");
    v["error"].as_str().unwrap_or_else(|| panic!("no error message: {v}")).to_string()
}

#[tokio::test]
async fn static_page_and_assets() {
    let f = fixture(None);
    for (uri, ct, needle) in [
        ("/", "text/html", "omni-overlay"),
        ("/app.js", "text/javascript", "EventSource"),
        ("/style.css", "text/css", "--panel"),
    ] {
        let resp = f.router.clone().oneshot(get(uri)).await.unwrap();
        assert_eq!(resp.status(), StatusCode::OK, "{uri}");
        assert!(resp.headers()[header::CONTENT_TYPE].to_str().unwrap().starts_with(ct));
        assert!(resp.headers().contains_key(header::CONTENT_SECURITY_POLICY));
        let body = axum::body::to_bytes(resp.into_body(), 1 << 20).await.unwrap();
        assert!(String::from_utf8_lossy(&body).contains(needle), "{uri}");
    }
    assert!(assert_error(&f.router, get("/../Cargo.toml"), StatusCode::NOT_FOUND).await.contains("no route"));
    assert_error(&f.router, get("/web/app.js"), StatusCode::NOT_FOUND).await;
    assert_error(&f.router, get("/api/target"), StatusCode::METHOD_NOT_ALLOWED).await;
}

#[tokio::test]
async fn status_tracks_classifications_counts() {
    let f = fixture(None);
    let mut journal = Journal::default();
    let rec = ClassRecord {
        track_id: 4,
        frame: 100,
        t_s: 4.0,
        omni: Some(ObjectClass::Car),
        votes: [1, 9, 0, 0],
        ptz_only: None,
        hybrid: None,
        ptz_votes: None,
        truth: Some(ObjectClass::Van),
    };
    journal.push(rec);
    journal.sample(4.0);
    f.publishers.journal.send_replace(Arc::new(journal));
    let (s, v) = call_json(&f.router, get("/api/status")).await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(v["omni"]["frame"], 7);
    assert_eq!(v["omni"]["geometry"]["width"], 528);
    assert_eq!(v["counts"]["car"], 1);
    assert_eq!(v["ptz"]["mode"], "idle");
    let (s, v) = call_json(&f.router, get("/api/tracks")).await;
    assert_eq!((s, v["frame"].clone(), v["tracks"].as_array().map(Vec::len)), (StatusCode::OK, json!(7), Some(0)));
    let (_, v) = call_json(&f.router, get("/api/classifications")).await;
    assert_eq!(v["records"][0]["omni"], "car");
    assert_eq!(v["records"][0]["truth"], "van");
    assert_eq!(v["records"][0]["ptz_only"], Value::Null);
    let (_, v) = call_json(&f.router, get("/api/counts")).await;
    assert_eq!(v["history"][0]["counts"]["car"], 1);
}

#[tokio::test]
async fn target_class_good_and_bad() {
    let f = fixture(None);
    let (s, v) = call_json(&f.router, post_json("/api/target", r#"{"class": "pedestrian"}"#)).await;
    assert_eq!((s, &v["target_class"]), (StatusCode::OK, &json!("pedestrian")));
    let (s, v) = call_json(&f.router, post_json("/api/target", r#"{"class": null}"#)).await;
    assert_eq!((s, &v["target_class"]), (StatusCode::OK, &Value::Null));
    let e = assert_error(&f.router, post_json("/api/target", r#"{"class": "bus"}"#), StatusCode::UNPROCESSABLE_ENTITY).await;
    assert!(e.contains("bus"), "{e}");
    assert_error(&f.router, post_json("/api/target", r#"{"class": "Car"}"#), StatusCode::UNPROCESSABLE_ENTITY).await;
    let e = assert_error(&f.router, post_json("/api/target", "{}"), StatusCode::UNPROCESSABLE_ENTITY).await;
    assert!(e.contains("class"), "{e}");
    assert_error(&f.router, post_json("/api/target", r#"{"class": "car", "x": 1}"#), StatusCode::UNPROCESSABLE_ENTITY).await;
    assert_error(&f.router, post_json("/api/target", "{not json"), StatusCode::BAD_REQUEST).await;
    let no_ct = Request::post("/api/target").body(Body::from(r#"{"class":"car"}"#)).unwrap();
    assert_error(&f.router, no_ct, StatusCode::UNSUPPORTED_MEDIA_TYPE).await;
    let big = format!(r#"{{"class": "car", "pad": "{}"}}"#, "x".repeat(4000));
    let e = assert_error(&f.router, post_json("/api/target", &big), StatusCode::PAYLOAD_TOO_LARGE).await;
    assert!(!e.is_empty());
    let got = f.commands.lock().unwrap().clone();
    assert_eq!(
        got,
        vec![PtzCommand::SetTarget { class: Some(ObjectClass::Pedestrian) }, PtzCommand::SetTarget { class: None }],
        "bad requests never reach the actor"
    );
}

#[tokio::test]
async fn follow_zoom_point_home() {
    let f = fixture(None);
    let (s, v) = call_json(&f.router, post_json("/api/follow", r#"{"enabled": false}"#)).await;
    assert_eq!((s, &v["follow_enabled"]), (StatusCode::OK, &json!(false)));
    assert_error(&f.router, post_json("/api/follow", r#"{"enabled": "yes"}"#), StatusCode::UNPROCESSABLE_ENTITY).await;
    assert_error(&f.router, post_json("/api/follow", r#"{}"#), StatusCode::UNPROCESSABLE_ENTITY).await;
    let (s, _) = call_json(&f.router, post_json("/api/zoom_follow", r#"{"enabled": true}"#)).await;
    assert_eq!(s, StatusCode::OK);
    assert_error(&f.router, post_json("/api/zoom_follow", r#"{"enabled": 1}"#), StatusCode::UNPROCESSABLE_ENTITY).await;
    let (s, _) = call_json(&f.router, post_json("/api/ptz/point", r#"{"x": 264.5, "y": 400}"#)).await;
    assert_eq!(s, StatusCode::OK);
    let e = assert_error(&f.router, post_json("/api/ptz/point", r#"{"x": 600, "y": 10}"#), StatusCode::UNPROCESSABLE_ENTITY).await;
    assert!(e.contains("outside"), "{e}");
    assert_error(&f.router, post_json("/api/ptz/point", r#"{"x": -1, "y": 10}"#), StatusCode::UNPROCESSABLE_ENTITY).await;
    let e = assert_error(&f.router, post_json("/api/ptz/point", r#"{"x": 510, "y": 10}"#), StatusCode::UNPROCESSABLE_ENTITY).await;
    assert!(e.contains("not reachable"), "{e}");
    assert_error(&f.router, post_json("/api/ptz/point", r#"{"x": 1}"#), StatusCode::UNPROCESSABLE_ENTITY).await;
    let (s, _) = call_json(&f.router, Request::post("/api/ptz/home").body(Body::empty()).unwrap()).await;
    assert_eq!(s, StatusCode::OK);
    let got = f.commands.lock().unwrap().clone();
    assert_eq!(
        got,
        vec![
            PtzCommand::SetFollow { enabled: false },
            PtzCommand::SetZoomFollow { enabled: true },
            PtzCommand::Point { x: 264.5, y: 400.0 },
            PtzCommand::Point { x: 510.0, y: 10.0 },
            PtzCommand::Home,
        ]
    );
}

#[tokio::test]
async fn commands_fail_with_503_when_the_actor_is_gone() {
    let web = WebSettings { recordings: PathBuf::from("/nonexistent"), token: None, max_body_bytes: 1024 };
    let (publishers, hub) = hub::hub(web);
    drop(publishers);
    let r = router(hub);
    let e = assert_error(&r, Request::post("/api/ptz/home").body(Body::empty()).unwrap(), StatusCode::SERVICE_UNAVAILABLE).await;
    assert!(e.contains("not running"), "{e}");
    // A missing recordings folder is an empty list, not an error.
    let (s, v) = call_json(&r, get("/api/recordings")).await;
    assert_eq!((s, v["recordings"].as_array().map(Vec::len)), (StatusCode::OK, Some(0)));
}

#[tokio::test]
async fn recordings_list_serve_and_refuse_traversal() {
    let f = fixture(None);
    let (s, v) = call_json(&f.router, get("/api/recordings")).await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(v["recordings"][0]["name"], "follow_0001_car.mp4");
    assert_eq!(v["recordings"][0]["url"], "/recordings/follow_0001_car.mp4");
    assert_eq!(v["recordings"].as_array().unwrap().len(), 1, "{v}");
    assert_eq!(v["recordings"][0]["meta"]["track_id"], 12);
    assert_eq!(v["recordings"][0]["meta"]["class"], "car");
    // Byte ranges, as a <video> element asks for them to seek.
    let req = Request::get("/recordings/follow_0001_car.mp4").header(header::RANGE, "bytes=4-9").body(Body::empty()).unwrap();
    let resp = f.router.clone().oneshot(req).await.unwrap();
    assert_eq!(resp.status(), StatusCode::PARTIAL_CONTENT);
    assert_eq!(resp.headers()[header::CONTENT_RANGE], "bytes 4-9/18");
    let body = axum::body::to_bytes(resp.into_body(), 1 << 20).await.unwrap();
    assert_eq!(&body[..], b"really");
    let req = Request::get("/recordings/follow_0001_car.mp4").header(header::RANGE, "bytes=50-").body(Body::empty()).unwrap();
    let resp = f.router.clone().oneshot(req).await.unwrap();
    assert_eq!(resp.status(), StatusCode::RANGE_NOT_SATISFIABLE);
    assert_error(&f.router, get("/recordings/.part-follow_0002_van.webm"), StatusCode::BAD_REQUEST).await;
    let resp = f.router.clone().oneshot(get("/recordings/follow_0001_car.mp4")).await.unwrap();
    assert_eq!(resp.status(), StatusCode::OK);
    assert_eq!(resp.headers()[header::CONTENT_TYPE], "video/mp4");
    let body = axum::body::to_bytes(resp.into_body(), 1 << 20).await.unwrap();
    assert_eq!(&body[..], b"not really a video");
    for bad in ["/recordings/..%2Fsecret.txt", "/recordings/.hidden", "/recordings/%2E%2E", "/recordings/a%5C..%5Csecret.txt"] {
        assert_error(&f.router, get(bad), StatusCode::BAD_REQUEST).await;
    }
    assert_error(&f.router, get("/recordings/../secret.txt"), StatusCode::NOT_FOUND).await;
    assert_error(&f.router, get("/recordings/missing.mp4"), StatusCode::NOT_FOUND).await;
}

#[tokio::test]
async fn metrics_are_prometheus_text() {
    let f = fixture(None);
    let mut journal = Journal::default();
    for c in [Some(ObjectClass::Van), None, Some(ObjectClass::Van)] {
        journal.push(ClassRecord { track_id: 1, frame: 1, t_s: 0.0, omni: c, votes: [0; 4], ptz_only: None, hybrid: None, ptz_votes: None, truth: None });
    }
    f.publishers.journal.send_replace(Arc::new(journal));
    let resp = f.router.clone().oneshot(get("/metrics")).await.unwrap();
    assert!(resp.headers()[header::CONTENT_TYPE].to_str().unwrap().starts_with("text/plain"));
    let (s, text) = call(&f.router, get("/metrics")).await;
    assert_eq!(s, StatusCode::OK);
    for needle in [
        "hybridcam_fps{loop=\"omni\"}",
        "hybridcam_classifications_total{class=\"van\"} 2",
        "hybridcam_classifications_total{class=\"unknown\"} 1",
        "hybridcam_ptz_moves_total 0",
        "hybridcam_dropped_frames_total{loop=\"omni\"} 0",
        "hybridcam_errors_total{source=\"omni\"} 0",
        "hybridcam_tracks 0",
        "hybridcam_http_requests_total 2",
    ] {
        assert!(text.contains(needle), "missing {needle} in\n{text}");
    }
    // Every sample line belongs to a family declared before it.
    let mut declared = std::collections::HashSet::new();
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("# TYPE ") {
            declared.insert(rest.split(' ').next().unwrap().to_string());
        } else if !line.starts_with('#') {
            let name = line.split(['{', ' ']).next().unwrap();
            assert!(declared.contains(name), "{name} used before its # TYPE");
        }
    }
}

#[tokio::test]
async fn token_is_required_everywhere_when_configured() {
    let f = fixture(Some(TOKEN));
    for uri in ["/", "/app.js", "/api/status", "/api/events", "/stream/omni.mjpg", "/metrics", "/recordings/follow_0001_car.mp4"] {
        let e = assert_error(&f.router, get(uri), StatusCode::UNAUTHORIZED).await;
        assert!(e.contains("token"), "{uri}: {e}");
    }
    let wrong = Request::get("/api/status").header("authorization", "Bearer wrong-token-0123456789").body(Body::empty()).unwrap();
    assert_error(&f.router, wrong, StatusCode::UNAUTHORIZED).await;
    let ok = Request::get("/api/status").header("authorization", format!("Bearer {TOKEN}")).body(Body::empty()).unwrap();
    assert_eq!(call(&f.router, ok).await.0, StatusCode::OK);
    assert_eq!(call(&f.router, get(&format!("/api/status?token={TOKEN}"))).await.0, StatusCode::OK);
    let post = Request::post(format!("/api/target?token={TOKEN}"))
        .header(header::CONTENT_TYPE, "application/json")
        .body(Body::from(r#"{"class":"van"}"#))
        .unwrap();
    assert_eq!(call(&f.router, post).await.0, StatusCode::OK);
    assert_eq!(f.commands.lock().unwrap().len(), 1, "only the authorised command arrived");
}

async fn next_chunk(body: &mut (impl futures_util::Stream<Item = Result<Bytes, axum::Error>> + Unpin)) -> Bytes {
    tokio::time::timeout(Duration::from_secs(5), body.next()).await.expect("stream stalled").expect("stream ended").unwrap()
}

#[tokio::test]
async fn sse_sends_snapshots_and_events_then_ends_with_the_loops() {
    let f = fixture(None);
    let resp = f.router.clone().oneshot(get("/api/events")).await.unwrap();
    assert_eq!(resp.status(), StatusCode::OK);
    assert_eq!(resp.headers()[header::CONTENT_TYPE], "text/event-stream");
    let mut body = resp.into_body().into_data_stream();
    let first = String::from_utf8(next_chunk(&mut body).await.to_vec()).unwrap();
    let data: Value = serde_json::from_str(first.trim().strip_prefix("data: ").unwrap()).unwrap();
    assert_eq!(data["type"], "ptz");
    let record = ClassRecord { track_id: 9, frame: 3, t_s: 0.1, omni: None, votes: [0; 4], ptz_only: None, hybrid: None, ptz_votes: None, truth: None };
    f.publishers.events.send(HubEvent::Classification { record }).unwrap();
    let mut saw = Vec::new();
    while saw.len() < 2 {
        let chunk = String::from_utf8(next_chunk(&mut body).await.to_vec()).unwrap();
        for line in chunk.lines().filter_map(|l| l.strip_prefix("data: ")) {
            let v: Value = serde_json::from_str(line).unwrap();
            saw.push(v["type"].as_str().unwrap().to_string());
            if v["type"] == "classification" {
                assert_eq!(v["record"]["track_id"], 9);
                assert_eq!(v["record"]["omni"], Value::Null);
            }
        }
        if saw.len() == 1 {
            f.publishers.omni.send_replace(Arc::new(OmniSnapshot { frame: 8, ..Default::default() }));
        }
    }
    assert_eq!(saw, ["classification", "omni"]);
    let metrics = Arc::clone(&f.publishers.metrics);
    assert_eq!(metrics.sse_clients.load(Ordering::Relaxed), 1);
    drop(f.publishers);
    let end = tokio::time::timeout(Duration::from_secs(5), body.next()).await.expect("stream did not end");
    assert!(end.is_none(), "the stream ends once the loops are gone");
    drop(body);
    assert_eq!(metrics.sse_clients.load(Ordering::Relaxed), 0);
}

#[tokio::test]
async fn mjpeg_shares_the_latest_frame_and_counts_viewers() {
    let f = fixture(None);
    let jpeg = |frame: u64, byte: u8| Some(Jpeg { frame, data: Bytes::from(vec![0xFF, 0xD8, byte, 0xFF, 0xD9]) });
    f.publishers.omni_jpeg.send_replace(jpeg(1, 1));
    let resp = f.router.clone().oneshot(get("/stream/omni.mjpg")).await.unwrap();
    assert_eq!(resp.status(), StatusCode::OK);
    let ct = resp.headers()[header::CONTENT_TYPE].to_str().unwrap().to_string();
    assert!(ct.starts_with("multipart/x-mixed-replace; boundary="), "{ct}");
    let metrics = Arc::clone(&f.publishers.metrics);
    assert_eq!(metrics.viewers(hub::Camera::Omni), 1);
    assert_eq!(metrics.viewers(hub::Camera::Ptz), 0);
    let mut body = resp.into_body().into_data_stream();
    let head = String::from_utf8(next_chunk(&mut body).await.to_vec()).unwrap();
    assert!(head.starts_with("--hybridcamframe\r\nContent-Type: image/jpeg\r\nContent-Length: 5\r\nX-Frame: 1"), "{head}");
    assert_eq!(&next_chunk(&mut body).await[..], &[0xFF, 0xD8, 1, 0xFF, 0xD9]);
    assert_eq!(&next_chunk(&mut body).await[..], b"\r\n");
    // Frames 2 and 3 arrive while the viewer is not reading: it skips straight to 3.
    f.publishers.omni_jpeg.send_replace(jpeg(2, 2));
    f.publishers.omni_jpeg.send_replace(jpeg(3, 3));
    let head = String::from_utf8(next_chunk(&mut body).await.to_vec()).unwrap();
    assert!(head.contains("X-Frame: 3"), "{head}");
    assert_eq!(next_chunk(&mut body).await[2], 3);
    drop(body);
    assert_eq!(metrics.viewers(hub::Camera::Omni), 0);
    // The PTZ stream exists too.
    let resp = f.router.clone().oneshot(get("/stream/ptz.mjpg")).await.unwrap();
    assert_eq!(resp.status(), StatusCode::OK);
}

/// The clips in `dir` with their sidecars and the number of frames each video decodes to.
fn recorded_clips(dir: &std::path::Path) -> Vec<(hybridcam::record::ClipMeta, u64)> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let path = e.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        assert!(!name.starts_with('.'), "a half-written clip was left behind: {name}");
        if path.extension().is_some_and(|x| x == "mp4") {
            let sidecar = hybridcam::record::sidecar_path(&path);
            let meta: hybridcam::record::ClipMeta = serde_json::from_slice(&std::fs::read(&sidecar).unwrap()).unwrap();
            assert_eq!(meta.video, name);
            let mut reader = hybridcam::video::VideoReader::open(path.to_str().unwrap()).unwrap();
            let mut img = hybridcam::image::BgrImage::new(0, 0);
            let mut n = 0;
            while reader.read_bgr(&mut img).unwrap() {
                n += 1;
            }
            out.push((meta, n));
        }
    }
    out
}

fn ptz_frame_size(hub: &hybridcam::dashboard::hub::Hub) -> [usize; 2] {
    hub.ptz.borrow().frame_size.unwrap()
}

fn test_config(recordings: PathBuf) -> Config {
    let mut raw = RawConfig::default();
    raw.site.recordings = Some(recordings);
    raw.ptz.target_class = None;
    Config::from_raw(raw, None).unwrap()
}

/// The real app in lockstep on the simulated site with the shipped LUT and PTZ models: the omni
/// loop tracks and classifies, the PTZ loop classifies objects (PTZ-only / hybrid answers reach
/// the hub and the log), takes the operator's target class and follows an object of it, every
/// event reaches the hub, and at the end the PTZ goes home. JPEG encoding runs only while someone
/// watches.
#[test]
fn app_runs_in_lockstep_and_follows_the_target_class() {
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let cfg = test_config(dir.path().to_path_buf());
    let mut scenario = Scenario::load(&Scenario::default_path(), Some(7), &[]).unwrap();
    scenario.duration_s = 20.0;
    let model = hybridcam::omni::bench::synthetic_model(HwMode::ImageAxes).unwrap();
    let frames = 400;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let lut = hybridcam::mapping::lut::Lut::load(&root.join("lut/default.json")).unwrap();
    let ptz_models = hybridcam::classify::svm::PtzClassifier::load_dir(&root.join("training/models")).unwrap();
    let site = Site { scenario, model, lut: Some(lut), ptz_models: Some(ptz_models) };
    let app = App::start(&cfg, site, Pacing::Lockstep { frames: Some(frames) }).unwrap();
    let hub = app.hub();
    let mut events = hub.subscribe();
    // Collect every event while the app runs (the broadcast is bounded; a reader must keep up).
    let collector = std::thread::spawn(move || {
        let mut all = Vec::new();
        loop {
            match events.blocking_recv() {
                Ok(e) => all.push(e),
                Err(tokio::sync::broadcast::error::RecvError::Lagged(n)) => panic!("collector lagged by {n}"),
                Err(tokio::sync::broadcast::error::RecvError::Closed) => return all,
            }
        }
    });
    let r = router(hub.clone());
    let snap: Value = rt.block_on(async {
        let (s, v) = call_json(&r, post_json("/api/target", r#"{"class": "car"}"#)).await;
        assert_eq!(s, StatusCode::OK, "{v}");
        v
    });
    assert_eq!(snap["target_class"], "car");
    let report = app.join().unwrap();
    assert_eq!(report.omni_frames, frames);
    assert!(report.ptz_homed);
    assert!(report.ptz_frames > 0 && report.ptz_frames <= frames);
    let journal = hub.journal.borrow().clone();
    assert!(!journal.records.is_empty(), "nothing was classified in {frames} frames");
    assert!(journal.records.iter().any(|r| r.truth.is_some()), "no record matched the ground truth");
    let omni = hub.omni.borrow().clone();
    assert_eq!(omni.frame, frames - 1);
    assert!(omni.health.frames == frames);
    let clips = recorded_clips(dir.path());
    let mut kinds = std::collections::BTreeSet::new();
    let mut followed = false;
    let mut follow_ids = Vec::new();
    let mut answers = Vec::new();
    let all = collector.join().unwrap();
    // The activity log holds the newest schedule events, commands and stopped votes, in the order sent.
    let activity: Vec<HubEvent> = all.iter().filter(|e| matches!(e, HubEvent::Schedule { .. } | HubEvent::Command { .. } | HubEvent::VotesStopped { .. })).cloned().collect();
    let log = hub.activity.borrow().clone();
    let newest = &activity[activity.len().saturating_sub(hybridcam::dashboard::hub::ACTIVITY_ENTRIES)..];
    assert!(!newest.is_empty());
    assert_eq!(log.entries.iter().cloned().collect::<Vec<_>>(), newest);
    let (s, v) = rt.block_on(call_json(&r, get("/api/activity")));
    assert_eq!(s, StatusCode::OK);
    // Through the same text as the response, so both sides parse each float the same way
    // (serde_json's default float parsing can miss the last bit of a round trip).
    let expected: Value = serde_json::from_str(&serde_json::to_string(newest).unwrap()).unwrap();
    assert_eq!(v["entries"], expected);
    drop(r);
    for e in all {
        match e {
            HubEvent::Schedule { event } => {
                let v = serde_json::to_value(&event).unwrap();
                if v["event"] == "started" && v["kind"] == "follow" {
                    followed = true;
                    follow_ids.push(v["track_id"].as_u64().unwrap());
                }
                kinds.insert(format!("schedule:{}", v["event"].as_str().unwrap()));
            }
            HubEvent::OmniEvent { event, .. } => {
                kinds.insert(format!("omni:{}", serde_json::to_value(event).unwrap()["event"].as_str().unwrap()));
            }
            HubEvent::Classification { .. } => {
                kinds.insert("classification".into());
            }
            HubEvent::PtzAnswer { track_id, ptz_only, hybrid, ptz_votes, .. } => {
                assert!(ptz_only.is_some() || hybrid.is_some(), "an empty PTZ answer for #{track_id}");
                assert!(ptz_votes.is_some_and(|v| v.frames > 0), "#{track_id} answered without a tally: {ptz_votes:?}");
                answers.push(track_id);
            }
            HubEvent::VotesStopped { track_id, speed_ratio, .. } => {
                assert!(!(0.2..=5.0).contains(&speed_ratio), "#{track_id} stopped at a speed ratio of {speed_ratio}");
                kinds.insert("votes_stopped".into());
            }
            HubEvent::Command { command, .. } => {
                assert_eq!(command, PtzCommand::SetTarget { class: Some(ObjectClass::Car) });
                kinds.insert("command".into());
            }
        }
    }
    for k in ["omni:entered_region", "classification", "command", "schedule:started"] {
        assert!(kinds.contains(k), "no {k} among {kinds:?}");
    }
    assert!(followed, "the PTZ never followed a car: {kinds:?}");
    // Every follow left a finished clip (the last one finished at shutdown) with its sidecar.
    assert_eq!(report.clips.failed, 0);
    assert_eq!(report.clips.clips as usize, clips.len());
    assert!(!clips.is_empty(), "no clip was recorded");
    for (meta, frames_decoded) in &clips {
        assert!(follow_ids.contains(&meta.track_id), "clip of #{} that was never followed ({follow_ids:?})", meta.track_id);
        assert_eq!(meta.class, ObjectClass::Car);
        assert_eq!(meta.frames, *frames_decoded, "{meta:?}");
        assert!(meta.frames > 0 && meta.end_s > meta.start_s && meta.dropped_frames == 0, "{meta:?}");
        assert_eq!([meta.width, meta.height], ptz_frame_size(&hub));
    }
    assert!(!answers.is_empty(), "no PTZ-only or hybrid answer in {frames} frames: {kinds:?}");
    // The log carries the answers of objects it has records of.
    let logged: Vec<u64> = journal.records.iter().filter(|r| r.ptz_only.is_some() || r.hybrid.is_some()).map(|r| r.track_id).collect();
    assert!(logged.iter().all(|id| answers.contains(id)), "log {logged:?} vs answers {answers:?}");
    let ptz = hub.ptz.borrow().clone();
    assert!(ptz.ptz_loop && ptz.aim == "lut" && ptz.frame_size.is_some(), "{ptz:?}");
    assert_eq!(ptz.target_class, Some(ObjectClass::Car));
    assert!(ptz.moves > 0);
    assert_eq!(hub.metrics.jpeg_encoded[0].load(Ordering::Relaxed), 0, "no viewer, no encoding");
}
