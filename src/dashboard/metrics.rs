//! `GET /metrics` in the Prometheus text format, written by hand from the snapshots and the
//! service's [`Metrics`](crate::dashboard::hub::Metrics) counters (no global recorder: each running service has its own).

use super::hub::{Camera, Hub, LoopHealth};
use crate::class::ObjectClass;
use crate::source::CameraState;
use std::fmt::Write;
use std::sync::atomic::Ordering;

fn family(out: &mut String, name: &str, kind: &str, help: &str) {
    let _ = writeln!(out, "# HELP hybridcam_{name} {help}\n# TYPE hybridcam_{name} {kind}");
}

fn loop_health(out: &mut String, h: [(&str, &LoopHealth); 2]) {
    family(out, "fps", "gauge", "Frames processed per second by each loop.");
    for (l, x) in h {
        let _ = writeln!(out, "hybridcam_fps{{loop=\"{l}\"}} {}", x.fps);
    }
    family(out, "stage_latency_seconds", "gauge", "Mean time per frame of each stage of each loop.");
    for (l, x) in h {
        for (stage, ms) in &x.stage_ms {
            let _ = writeln!(out, "hybridcam_stage_latency_seconds{{loop=\"{l}\",stage=\"{stage}\"}} {}", ms / 1e3);
        }
    }
    family(out, "frames_total", "counter", "Frames processed by each loop.");
    for (l, x) in h {
        let _ = writeln!(out, "hybridcam_frames_total{{loop=\"{l}\"}} {}", x.frames);
    }
    family(out, "dropped_frames_total", "counter", "Camera frames a loop skipped because it was behind.");
    for (l, x) in h {
        let _ = writeln!(out, "hybridcam_dropped_frames_total{{loop=\"{l}\"}} {}", x.dropped_frames);
    }
}

/// The metrics page.
pub fn render(hub: &Hub) -> String {
    let omni = hub.omni.borrow().clone();
    let ptz = hub.ptz.borrow().clone();
    let journal = hub.journal.borrow().clone();
    let m = &hub.metrics;
    let mut out = String::with_capacity(4096);
    loop_health(&mut out, [("omni", &omni.health), ("ptz", &ptz.health)]);
    let _ = writeln!(out, "hybridcam_dropped_frames_total{{loop=\"ptz_queue\"}} {}", m.ptz_queue_dropped.load(Ordering::Relaxed));
    family(&mut out, "tracks", "gauge", "Live omni tracks (tentative included).");
    let _ = writeln!(out, "hybridcam_tracks {}", omni.tracks.len());
    family(&mut out, "classifications_total", "counter", "Objects classified by the omni loop, by class.");
    for c in ObjectClass::ALL.map(Some).into_iter().chain([None]) {
        let name = c.map_or("unknown", |c| c.name());
        let _ = writeln!(out, "hybridcam_classifications_total{{class=\"{name}\"}} {}", journal.counts.get(c));
    }
    family(&mut out, "ptz_moves_total", "counter", "Move and home commands sent to the PTZ driver.");
    let _ = writeln!(out, "hybridcam_ptz_moves_total {}", ptz.moves);
    family(&mut out, "ptz_skipped_jobs_total", "counter", "PTZ jobs the scheduler skipped.");
    let _ = writeln!(out, "hybridcam_ptz_skipped_jobs_total {}", ptz.skipped_total);
    family(&mut out, "ptz_driver_up", "gauge", "1 while the last PTZ driver call succeeded.");
    let _ = writeln!(out, "hybridcam_ptz_driver_up {}", u8::from(ptz.driver.ok));
    let cam = &omni.camera;
    family(&mut out, "camera_up", "gauge", "1 while the camera delivers frames.");
    let _ = writeln!(out, "hybridcam_camera_up{{camera=\"omni\"}} {}", u8::from(cam.state.is_up()));
    if let Some(c) = &ptz.camera {
        let _ = writeln!(out, "hybridcam_camera_up{{camera=\"ptz\"}} {}", u8::from(c.state.is_up()));
    }
    family(&mut out, "camera_state", "gauge", "The camera's link state (1 for the current one).");
    for name in CameraState::NAMES {
        let _ = writeln!(out, "hybridcam_camera_state{{camera=\"omni\",state=\"{name}\"}} {}", u8::from(cam.state.name() == name));
    }
    family(&mut out, "camera_reconnects_total", "counter", "Times the camera came back after a drop.");
    let _ = writeln!(out, "hybridcam_camera_reconnects_total{{camera=\"omni\"}} {}", cam.reconnects);
    if let Some(c) = &ptz.camera {
        let _ = writeln!(out, "hybridcam_camera_reconnects_total{{camera=\"ptz\"}} {}", c.reconnects);
    }
    family(&mut out, "camera_loops_total", "counter", "Times a looping video file started again.");
    let _ = writeln!(out, "hybridcam_camera_loops_total{{camera=\"omni\"}} {}", cam.loops);
    family(&mut out, "errors_total", "counter", "Errors by source.");
    let _ = writeln!(out, "hybridcam_errors_total{{source=\"omni\"}} {}", omni.health.errors);
    let _ = writeln!(out, "hybridcam_errors_total{{source=\"omni_camera\"}} {}", cam.errors);
    let _ = writeln!(out, "hybridcam_errors_total{{source=\"ptz_driver\"}} {}", ptz.driver.errors);
    let _ = writeln!(out, "hybridcam_errors_total{{source=\"ptz_camera\"}} {}", ptz.camera.as_ref().map_or(0, |c| c.errors));
    let _ = writeln!(out, "hybridcam_errors_total{{source=\"http_5xx\"}} {}", m.http_server_errors.load(Ordering::Relaxed));
    family(&mut out, "http_requests_total", "counter", "HTTP requests received.");
    let _ = writeln!(out, "hybridcam_http_requests_total {}", m.http_requests.load(Ordering::Relaxed));
    family(&mut out, "http_client_errors_total", "counter", "HTTP requests answered with a 4xx status.");
    let _ = writeln!(out, "hybridcam_http_client_errors_total {}", m.http_client_errors.load(Ordering::Relaxed));
    family(&mut out, "stream_viewers", "gauge", "Connected MJPEG viewers per stream.");
    for cam in [Camera::Omni, Camera::Ptz] {
        let _ = writeln!(out, "hybridcam_stream_viewers{{stream=\"{}\"}} {}", cam.name(), m.viewers(cam));
    }
    family(&mut out, "jpeg_frames_encoded_total", "counter", "Frames JPEG-encoded per stream (once per frame for all viewers).");
    for cam in [Camera::Omni, Camera::Ptz] {
        let n = m.jpeg_encoded[cam as usize].load(Ordering::Relaxed);
        let _ = writeln!(out, "hybridcam_jpeg_frames_encoded_total{{stream=\"{}\"}} {n}", cam.name());
    }
    family(&mut out, "sse_clients", "gauge", "Connected event-stream clients.");
    let _ = writeln!(out, "hybridcam_sse_clients {}", m.sse_clients.load(Ordering::Relaxed));
    out
}
