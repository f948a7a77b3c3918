//! Where the omni loop's frames come from: the simulator, a video file, or a network camera
//! (RTSP/HTTP through OpenCV's FFmpeg backend), behind one [`FrameSource`] trait.
//!
//! The loop asks a source for its next frame; a source answers with a frame and its timestamp, with
//! "nothing yet" ([`Next::Waiting`], a live camera between frames or while it is down) or with
//! "no more" ([`Next::Ended`], a file without looping). Faults are values, not panics: a corrupt
//! frame is a [`SourceError`] the loop counts and goes on from, a dropped network camera is a
//! [`CameraState`] the dashboard shows while the source reconnects on its own.
//!
//! Frame size: the omni pipeline, the LUT and the region geometry are all in pixels of the
//! configured omni camera, so every source delivers exactly that size. A frame of another size is
//! handled by [`FrameFit`]: by default scaled to fit with its aspect ratio kept and centred on black
//! (letterbox — stretching would change the blob shapes the kNN classifies); `stretch` fills the
//! frame; `reject` makes each such frame a [`SourceError::FrameSize`] (for a site whose LUT was
//! calibrated on the camera's native pixels, where any rescaling is a wiring mistake).

pub mod file;
pub mod link;
pub mod sim;
pub mod stream;

pub use file::FileSource;
pub use link::{Backoff, Link};
pub use sim::SimSource;
pub use stream::StreamSource;

use crate::image::BgrImage;
use crate::sim::truth::FrameTruth;
use opencv::core::{Mat, Scalar, Size, BORDER_CONSTANT};
use opencv::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use thiserror::Error;

/// Why a source could not open or deliver a frame. Every variant names the source (passwords in
/// URLs are masked).
#[derive(Debug, Error)]
pub enum SourceError {
    #[error("omni source {source_name}: cannot open: {reason}")]
    Open { source_name: String, reason: String },
    #[error("omni source {source_name}: frame {frame}: {reason}")]
    Frame { source_name: String, frame: u64, reason: String },
    /// The file ended well before the frame count of its header.
    #[error("omni source {source_name}: ended after {read} of {expected} frames (truncated or corrupt)")]
    Truncated { source_name: String, read: u64, expected: u64 },
    /// A frame of another size than the omni camera's, with `resize = "reject"`.
    #[error("omni source {source_name}: frame {frame} is {got_w}x{got_h}, the omni camera is configured as {want_w}x{want_h} (omni.resize = \"reject\")")]
    FrameSize { source_name: String, frame: u64, got_w: usize, got_h: usize, want_w: usize, want_h: usize },
    #[error("omni source {source_name}: cannot start its reader thread: {reason}")]
    Thread { source_name: String, reason: String },
}

/// What the config or `--omni-source` names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SourceSpec {
    /// The simulated site's omni camera.
    Sim,
    File(PathBuf),
    /// A network camera (`rtsp://`, `rtsps://`, `http://`, `https://`, `rtmp://`, `udp://`,
    /// `tcp://`, `srt://`), opened with OpenCV's FFmpeg backend.
    Url(String),
}

/// URL schemes FFmpeg reads live video from.
const SCHEMES: [&str; 8] = ["rtsp", "rtsps", "http", "https", "rtmp", "udp", "tcp", "srt"];

impl SourceSpec {
    /// `"sim"`, `"file:PATH"`, a URL with one of the supported schemes, or a plain path.
    pub fn parse(text: &str) -> Result<Self, String> {
        let t = text.trim();
        if t.is_empty() {
            return Err("is empty (use \"sim\", \"file:PATH\" or a camera URL)".into());
        }
        if t == "sim" {
            return Ok(Self::Sim);
        }
        if let Some(p) = t.strip_prefix("file:") {
            let p = p.strip_prefix("//").unwrap_or(p);
            return if p.is_empty() { Err("\"file:\" needs a path".into()) } else { Ok(Self::File(PathBuf::from(p))) };
        }
        if let Some((scheme, rest)) = t.split_once("://") {
            let s = scheme.to_ascii_lowercase();
            if !SCHEMES.contains(&s.as_str()) {
                return Err(format!("URL scheme {scheme:?} is not supported (use one of {})", SCHEMES.join(", ")));
            }
            if rest.is_empty() {
                return Err(format!("{} has no host", redact_url(t)));
            }
            return Ok(Self::Url(t.to_string()));
        }
        Ok(Self::File(PathBuf::from(t)))
    }

    /// For logs and the dashboard: the URL with its password masked.
    pub fn describe(&self) -> String {
        match self {
            Self::Sim => "simulator".into(),
            Self::File(p) => format!("file {}", p.display()),
            Self::Url(u) => redact_url(u),
        }
    }
}

/// `scheme://user:secret@host/...` → `scheme://user:***@host/...`; other text as it is.
pub fn redact_url(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else { return url.to_string() };
    let auth_end = rest.find('/').unwrap_or(rest.len());
    let (authority, path) = rest.split_at(auth_end);
    match authority.rsplit_once('@') {
        Some((userinfo, host)) => {
            let user = userinfo.split_once(':').map_or(userinfo, |(u, _)| u);
            let masked = if userinfo.contains(':') { format!("{user}:***") } else { user.to_string() };
            format!("{scheme}://{masked}@{host}{path}")
        }
        None => url.to_string(),
    }
}

/// What to do with a frame whose size is not the omni camera's (see the module docs).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrameFit {
    /// Scale keeping the aspect ratio, centred on black.
    #[default]
    Fit,
    /// Scale each axis to fill the frame.
    Stretch,
    /// Refuse the frame ([`SourceError::FrameSize`]).
    Reject,
}

/// Everything a file or network source needs.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceSettings {
    pub spec: SourceSpec,
    /// Files: start again at the end instead of ending.
    pub looping: bool,
    /// Network cameras: no frame for this long means the stream stalled (reconnect).
    pub stall_timeout_s: f64,
    pub backoff: Backoff,
    pub fit: FrameFit,
}

impl Default for SourceSettings {
    fn default() -> Self {
        Self { spec: SourceSpec::Sim, looping: true, stall_timeout_s: 5.0, backoff: Backoff::default(), fit: FrameFit::Fit }
    }
}

/// The camera's link as the dashboard shows it.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum CameraState {
    /// Opening (attempt n since frames last flowed).
    Connecting { attempt: u32 },
    Up,
    /// Connected but silent, or failed without a retry scheduled yet.
    Down { reason: String },
    /// Failed; the next attempt is `retry_in_s` after the failure.
    Reconnecting { attempt: u32, reason: String, retry_in_s: f64 },
    /// A file without looping reached its end (or its corrupt part).
    Ended { reason: String },
}

impl Default for CameraState {
    fn default() -> Self {
        Self::Connecting { attempt: 1 }
    }
}

impl CameraState {
    pub const NAMES: [&'static str; 5] = ["connecting", "up", "down", "reconnecting", "ended"];

    pub fn name(&self) -> &'static str {
        match self {
            Self::Connecting { .. } => "connecting",
            Self::Up => "up",
            Self::Down { .. } => "down",
            Self::Reconnecting { .. } => "reconnecting",
            Self::Ended { .. } => "ended",
        }
    }

    pub fn is_up(&self) -> bool {
        matches!(self, Self::Up)
    }
}

/// A source's health for the dashboard and `/metrics`.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct CameraHealth {
    /// [`FrameSource::describe`].
    pub source: String,
    /// Flattened: `{"state": "up", …}` / `{"state": "down", "reason": …}` beside the counters.
    #[serde(flatten)]
    pub state: CameraState,
    /// Times a network camera came back after it had delivered before.
    pub reconnects: u64,
    /// Open, read and decode failures.
    pub errors: u64,
    pub last_error: Option<String>,
    /// Times a looping file started again.
    pub loops: u64,
}

/// A delivered frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameInfo {
    /// Frame number since the source started, counting frames skipped or dropped as late (so a
    /// gap in the numbers is frames the loop never saw).
    pub index: u64,
    /// Seconds since the source started (files: from the container's timestamps, going on across
    /// loops; cameras: arrival time).
    pub t_s: f64,
}

/// What [`FrameSource::next_frame`] returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Next {
    Frame(FrameInfo),
    /// No new frame yet (a live camera between frames, or down); ask again.
    Waiting,
    /// No frame will ever come (a file that ended, not looping).
    Ended,
}

/// A source of omni frames, owned by the omni loop's thread.
pub trait FrameSource: Send {
    /// The rate to play at when the loop paces the source (the simulator, files); `None` for a
    /// live camera, which delivers at its own pace.
    fn clocked_fps(&self) -> Option<f64>;

    /// The next frame into `out`, at the configured omni size. A clocked source skips ahead to
    /// frame `want` (the one due on the loop's clock) if it is behind; a live source returns its
    /// newest frame, waiting briefly (≤ 0.1 s) for one, and ignores `want`.
    fn next_frame(&mut self, want: u64, out: &mut BgrImage) -> Result<Next, SourceError>;

    /// One line for the dashboard ("simulator", "file clips/x.avi", a masked URL).
    fn describe(&self) -> String;

    /// The link's state and counters now.
    fn health(&self) -> CameraHealth;

    /// Ground truth of the last frame (the simulator only).
    fn truth(&self) -> Option<FrameTruth> {
        None
    }
}

/// Opens a file or network source delivering `width` x `height` frames. (The simulator is built
/// with [`SimSource::new`]: it needs the site's [`crate::sim::Simulator`].)
pub fn open(settings: &SourceSettings, width: usize, height: usize) -> Result<Box<dyn FrameSource>, SourceError> {
    let shaper = Shaper::new(width, height, settings.fit);
    match &settings.spec {
        SourceSpec::Sim => Err(SourceError::Open {
            source_name: "simulator".into(),
            reason: "the simulator source is built from the site's simulator (SimSource::new)".into(),
        }),
        SourceSpec::File(p) => Ok(Box::new(FileSource::open(p, settings.looping, shaper)?)),
        SourceSpec::Url(u) => Ok(Box::new(StreamSource::start(u, settings.stall_timeout_s, settings.backoff, shaper)?)),
    }
}

/// Brings decoded frames to the omni camera's size ([`FrameFit`]), reusing its buffers.
pub struct Shaper {
    pub width: usize,
    pub height: usize,
    pub fit: FrameFit,
    scaled: Mat,
    padded: Mat,
}

impl Shaper {
    pub fn new(width: usize, height: usize, fit: FrameFit) -> Self {
        Self { width, height, fit, scaled: Mat::default(), padded: Mat::default() }
    }

    /// The output size of a `w` x `h` frame scaled by [`FrameFit::Fit`] (before the padding).
    pub fn fit_size(&self, w: usize, h: usize) -> (usize, usize) {
        let s = (self.width as f64 / w as f64).min(self.height as f64 / h as f64);
        let nw = ((w as f64 * s).round() as usize).clamp(1, self.width);
        let nh = ((h as f64 * s).round() as usize).clamp(1, self.height);
        (nw, nh)
    }

    /// Copies `mat` (8-bit grey or BGR) into `out` at the configured size.
    pub fn shape(&mut self, mat: &Mat, out: &mut BgrImage, source_name: &str, frame: u64) -> Result<(), SourceError> {
        let frame_err = |reason: String| SourceError::Frame { source_name: source_name.to_string(), frame, reason };
        let (w, h) = (mat.cols().max(0) as usize, mat.rows().max(0) as usize);
        if w == 0 || h == 0 {
            return Err(frame_err("empty frame".into()));
        }
        if (w, h) == (self.width, self.height) {
            return crate::video::mat_to_bgr(mat, out).map_err(frame_err);
        }
        let cv = |e: opencv::Error| frame_err(format!("resizing {w}x{h} to {}x{}: {}", self.width, self.height, e.message));
        let (nw, nh) = match self.fit {
            FrameFit::Reject => {
                return Err(SourceError::FrameSize {
                    source_name: source_name.to_string(),
                    frame,
                    got_w: w,
                    got_h: h,
                    want_w: self.width,
                    want_h: self.height,
                })
            }
            FrameFit::Stretch => (self.width, self.height),
            FrameFit::Fit => self.fit_size(w, h),
        };
        // Area averaging when shrinking (no aliasing), bilinear when enlarging.
        let interp = if nw * nh < w * h { opencv::imgproc::INTER_AREA } else { opencv::imgproc::INTER_LINEAR };
        opencv::imgproc::resize(mat, &mut self.scaled, Size::new(nw as i32, nh as i32), 0.0, 0.0, interp).map_err(cv)?;
        if (nw, nh) == (self.width, self.height) {
            return crate::video::mat_to_bgr(&self.scaled, out).map_err(frame_err);
        }
        let (top, left) = ((self.height - nh) / 2, (self.width - nw) / 2);
        let (bottom, right) = (self.height - nh - top, self.width - nw - left);
        opencv::core::copy_make_border(
            &self.scaled,
            &mut self.padded,
            top as i32,
            bottom as i32,
            left as i32,
            right as i32,
            BORDER_CONSTANT,
            Scalar::all(0.0),
        )
        .map_err(cv)?;
        crate::video::mat_to_bgr(&self.padded, out).map_err(frame_err)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The dashboard reads `camera.state` as a word and the reason beside it.
    #[test]
    fn camera_health_json_is_flat() {
        let up = CameraHealth { state: CameraState::Up, ..Default::default() };
        assert_eq!(serde_json::to_value(&up).unwrap()["state"], "up");
        let down = CameraHealth { state: CameraState::Down { reason: "stalled".into() }, ..Default::default() };
        let v = serde_json::to_value(&down).unwrap();
        assert_eq!((v["state"].as_str(), v["reason"].as_str()), (Some("down"), Some("stalled")));
    }

    #[test]
    fn specs_parse_and_urls_are_masked() {
        assert_eq!(SourceSpec::parse("sim").unwrap(), SourceSpec::Sim);
        assert_eq!(SourceSpec::parse("file:a/b.avi").unwrap(), SourceSpec::File("a/b.avi".into()));
        assert_eq!(SourceSpec::parse("clip.avi").unwrap(), SourceSpec::File("clip.avi".into()));
        let u = SourceSpec::parse("rtsp://admin:hunter2@10.0.0.5:554/stream1").unwrap();
        assert_eq!(u.describe(), "rtsp://admin:***@10.0.0.5:554/stream1");
        assert_eq!(redact_url("http://cam/x@y"), "http://cam/x@y");
        assert_eq!(redact_url("http://u@cam/"), "http://u@cam/");
        assert!(SourceSpec::parse("ftp://x").unwrap_err().contains("ftp"));
        assert!(SourceSpec::parse("").is_err());
        assert!(SourceSpec::parse("file:").is_err());
    }

    fn mat(w: i32, h: i32, v: u8) -> Mat {
        Mat::new_rows_cols_with_default(h, w, opencv::core::CV_8UC3, Scalar::all(v as f64)).unwrap()
    }

    #[test]
    fn frames_of_another_size_are_letterboxed_stretched_or_rejected() {
        let mut out = BgrImage::new(0, 0);
        // 320x240 (4:3) into 528x480: scaled by 1.65 to 528x396, 42 black rows above and below.
        let mut s = Shaper::new(528, 480, FrameFit::Fit);
        assert_eq!(s.fit_size(320, 240), (528, 396));
        s.shape(&mat(320, 240, 200), &mut out, "t", 0).unwrap();
        assert_eq!((out.width, out.height), (528, 480));
        assert_eq!(out.get(264, 41), [0, 0, 0]);
        assert_eq!(out.get(264, 42), [200, 200, 200]);
        assert_eq!(out.get(264, 437), [200, 200, 200]);
        assert_eq!(out.get(264, 438), [0, 0, 0]);
        let mut s = Shaper::new(528, 480, FrameFit::Stretch);
        s.shape(&mat(320, 240, 90), &mut out, "t", 0).unwrap();
        assert_eq!(out.get(0, 0), [90, 90, 90]);
        assert_eq!(out.get(527, 479), [90, 90, 90]);
        let mut s = Shaper::new(528, 480, FrameFit::Reject);
        let e = s.shape(&mat(320, 240, 1), &mut out, "cam", 7).unwrap_err().to_string();
        assert!(e.contains("320x240") && e.contains("528x480") && e.contains("frame 7") && e.contains("cam"), "{e}");
        s.shape(&mat(528, 480, 5), &mut out, "cam", 8).unwrap();
        assert_eq!(out.get(10, 10), [5, 5, 5]);
    }
}
