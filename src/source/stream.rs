//! A network camera (RTSP/HTTP/… URL) as a [`FrameSource`], read through OpenCV's FFmpeg backend on
//! its own thread.
//!
//! The reader thread keeps only the newest frame: a frame the omni loop has not taken when the
//! next one arrives is dropped (it shows as a gap in [`FrameInfo::index`], which the loop counts as
//! dropped frames) — a slow loop never builds a queue and always works on the present. The thread
//! detects a failed open or read and a stalled stream (no frame for `stall_timeout_s`: FFmpeg's
//! read timeout is set to it, and the omni loop's side reports the camera down by the same rule
//! even while the reader is still blocked) and reconnects with exponential backoff ([`Link`]).
//! Timestamps are arrival times on a monotonic clock since the source started: camera clocks and
//! RTP timestamps restart with every reconnect, arrival time does not.

use super::link::{Backoff, Link};
use super::{redact_url, CameraHealth, FrameInfo, FrameSource, Next, Shaper, SourceError};
use crate::clock::{Clock, SystemClock};
use crate::image::BgrImage;
use opencv::core::{Mat, Vector};
use opencv::prelude::*;
use opencv::videoio::{self, VideoCapture};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::Duration;

/// Longest [`FrameSource::next_frame`] waits for a frame, so the loop sees a stop request soon.
const POLL: Duration = Duration::from_millis(100);
/// Longest the reader sleeps at a time while waiting to retry (to see a stop request).
const RETRY_SLICE: Duration = Duration::from_millis(50);

/// What the reader thread shares with the source.
struct Slot {
    /// The newest frame not yet taken, with its index and arrival time.
    frame: Option<(Mat, u64, f64)>,
    /// Frames received so far (the next frame's index).
    received: u64,
    link: Link,
    errors: u64,
    last_error: Option<String>,
}

struct Shared {
    slot: Mutex<Slot>,
    arrived: Condvar,
    stop: AtomicBool,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Slot> {
        // A panic on the reader thread while holding the lock leaves plain data: still usable.
        self.slot.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// A live camera; dropping it stops the reader thread (at its next read timeout at the latest).
pub struct StreamSource {
    shared: Arc<Shared>,
    clock: SystemClock,
    name: String,
    shaper: Shaper,
}

impl StreamSource {
    /// Starts the reader thread for `url`. Never fails on an unreachable camera (that is a state,
    /// and the reader keeps trying); only if the thread cannot start.
    pub fn start(url: &str, stall_timeout_s: f64, backoff: Backoff, shaper: Shaper) -> Result<Self, SourceError> {
        let name = redact_url(url);
        let clock = SystemClock::new();
        let shared = Arc::new(Shared {
            slot: Mutex::new(Slot {
                frame: None,
                received: 0,
                link: Link::new(backoff, stall_timeout_s),
                errors: 0,
                last_error: None,
            }),
            arrived: Condvar::new(),
            stop: AtomicBool::new(false),
        });
        let reader = Reader { url: url.to_string(), name: name.clone(), stall_timeout_s, shared: Arc::clone(&shared), clock };
        std::thread::Builder::new()
            .name("omni-camera".into())
            .spawn(move || reader.run())
            .map_err(|e| SourceError::Thread { source_name: name.clone(), reason: e.to_string() })?;
        Ok(Self { shared, clock, name, shaper })
    }
}

impl Drop for StreamSource {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
    }
}

impl FrameSource for StreamSource {
    fn clocked_fps(&self) -> Option<f64> {
        None
    }

    fn next_frame(&mut self, _want: u64, out: &mut BgrImage) -> Result<Next, SourceError> {
        let mut slot = self.shared.lock();
        if slot.frame.is_none() {
            slot = self.shared.arrived.wait_timeout(slot, POLL).unwrap_or_else(|e| e.into_inner()).0;
        }
        let Some((mat, index, t_s)) = slot.frame.take() else { return Ok(Next::Waiting) };
        drop(slot);
        if let Err(e) = self.shaper.shape(&mat, out, &self.name, index) {
            let mut slot = self.shared.lock();
            slot.errors += 1;
            slot.last_error = Some(e.to_string());
            return Err(e);
        }
        Ok(Next::Frame(FrameInfo { index, t_s }))
    }

    fn describe(&self) -> String {
        self.name.clone()
    }

    fn health(&self) -> CameraHealth {
        let slot = self.shared.lock();
        CameraHealth {
            source: self.name.clone(),
            state: slot.link.state_at(self.clock.now_s()),
            reconnects: slot.link.reconnects(),
            errors: slot.errors,
            last_error: slot.last_error.clone(),
            loops: 0,
        }
    }
}

/// The reader thread.
struct Reader {
    url: String,
    name: String,
    stall_timeout_s: f64,
    shared: Arc<Shared>,
    clock: SystemClock,
}

impl Reader {
    fn open(&self) -> Result<VideoCapture, String> {
        // FFmpeg's interrupt callback enforces both: a camera that accepts the connection and
        // then says nothing must not block the reader forever.
        let ms = (self.stall_timeout_s * 1e3).round().clamp(100.0, 600_000.0) as i32;
        let params = Vector::<i32>::from_slice(&[videoio::CAP_PROP_OPEN_TIMEOUT_MSEC, ms, videoio::CAP_PROP_READ_TIMEOUT_MSEC, ms]);
        let cap = VideoCapture::from_file_with_params(&self.url, videoio::CAP_FFMPEG, &params).map_err(|e| e.message)?;
        if cap.is_opened().map_err(|e| e.message)? {
            Ok(cap)
        } else {
            Err("OpenCV's FFmpeg backend could not open it (unreachable, refused or not a video stream)".into())
        }
    }

    fn failed(&self, reason: String) {
        let now = self.clock.now_s();
        let mut slot = self.shared.lock();
        slot.link.failed(now, reason.clone());
        slot.errors += 1;
        tracing::warn!("omni camera {}: {reason}; retrying in {:.1} s", self.name, slot.link.wait_s(now));
        slot.last_error = Some(reason);
    }

    fn run(self) {
        let mut cap: Option<VideoCapture> = None;
        let mut mat = Mat::default();
        while !self.shared.stop.load(Ordering::Acquire) {
            let Some(c) = cap.as_mut() else {
                let wait = {
                    let mut slot = self.shared.lock();
                    let now = self.clock.now_s();
                    if slot.link.should_connect(now) {
                        slot.link.connecting();
                        None
                    } else {
                        Some(slot.link.wait_s(now))
                    }
                };
                if let Some(w) = wait {
                    std::thread::sleep(Duration::from_secs_f64(w).min(RETRY_SLICE));
                    continue;
                }
                match self.open() {
                    Ok(c) => {
                        self.shared.lock().link.connected(self.clock.now_s());
                        tracing::info!("omni camera {}: connected", self.name);
                        cap = Some(c);
                    }
                    Err(reason) => self.failed(format!("cannot open: {reason}")),
                }
                continue;
            };
            match c.read(&mut mat) {
                Ok(true) if !mat.empty() => {
                    let now = self.clock.now_s();
                    let mut slot = self.shared.lock();
                    let was_up = slot.link.state().is_up();
                    slot.link.frame(now);
                    let index = slot.received;
                    slot.received += 1;
                    // The newest frame wins; one the loop did not take is dropped (an index gap).
                    slot.frame = Some((std::mem::take(&mut mat), index, now));
                    drop(slot);
                    self.shared.arrived.notify_one();
                    if !was_up {
                        tracing::info!("omni camera {}: frames flowing", self.name);
                    }
                }
                Ok(_) => {
                    cap = None;
                    let stalled = self.shared.lock().link.stalled(self.clock.now_s());
                    self.failed(if stalled {
                        format!("no frame for more than {:.1} s (stalled)", self.stall_timeout_s)
                    } else {
                        "the stream ended or dropped".into()
                    });
                }
                Err(e) => {
                    cap = None;
                    self.failed(format!("read failed: {}", e.message));
                }
            }
        }
    }
}
