//! MJPEG live streams (`multipart/x-mixed-replace`). Each camera's frames are encoded once by the
//! app's encoder thread and shared through a `watch`; every viewer only clones the bytes. A viewer
//! whose socket is slow is simply asked for its next part later and then gets the newest frame —
//! frames in between are skipped for it alone.

use super::hub::{Camera, Hub, Jpeg, Metrics};
use axum::body::{Body, Bytes};
use axum::http::header;
use axum::response::Response;
use std::collections::VecDeque;
use std::convert::Infallible;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use tokio::sync::watch;

/// Multipart boundary of the streams.
pub const BOUNDARY: &str = "hybridcamframe";

/// Counts a viewer while its stream lives (the encoders work only while someone watches).
pub struct ViewerGuard {
    metrics: Arc<Metrics>,
    cam: Camera,
}

impl ViewerGuard {
    pub fn new(metrics: Arc<Metrics>, cam: Camera) -> Self {
        metrics.viewers[cam as usize].fetch_add(1, Ordering::Relaxed);
        Self { metrics, cam }
    }
}

impl Drop for ViewerGuard {
    fn drop(&mut self) {
        self.metrics.viewers[self.cam as usize].fetch_sub(1, Ordering::Relaxed);
    }
}

struct Viewer {
    rx: watch::Receiver<Option<Jpeg>>,
    pending: VecDeque<Bytes>,
    _guard: ViewerGuard,
}

fn parts(j: &Jpeg) -> [Bytes; 3] {
    let head = format!(
        "--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {}\r\nX-Frame: {}\r\n\r\n",
        j.data.len(),
        j.frame
    );
    [Bytes::from(head), j.data.clone(), Bytes::from_static(b"\r\n")]
}

/// The MJPEG response for one camera; ends when the camera's encoder ends (shutdown).
pub fn mjpeg(hub: &Hub, cam: Camera) -> Response {
    let mut rx = hub.jpeg(cam);
    let mut pending = VecDeque::new();
    if let Some(j) = rx.borrow_and_update().as_ref() {
        pending.extend(parts(j));
    }
    let viewer = Viewer { rx, pending, _guard: ViewerGuard::new(Arc::clone(&hub.metrics), cam) };
    let stream = futures_util::stream::unfold(viewer, |mut v| async move {
        loop {
            if let Some(b) = v.pending.pop_front() {
                return Some((Ok::<Bytes, Infallible>(b), v));
            }
            v.rx.changed().await.ok()?;
            let latest = v.rx.borrow_and_update().clone();
            if let Some(j) = latest {
                v.pending.extend(parts(&j));
            }
        }
    });
    Response::builder()
        .header(header::CONTENT_TYPE, format!("multipart/x-mixed-replace; boundary={BOUNDARY}"))
        .header(header::CACHE_CONTROL, "no-store")
        .body(Body::from_stream(stream))
        .unwrap_or_default()
}
