//! A video file as a [`FrameSource`]: clocked at the file's frame rate, optionally looping, with
//! timestamps from the container (`CAP_PROP_POS_MSEC`, or frame index / fps where the container
//! has none) that keep growing across loops, so the tracker and the PTZ clock never go back.
//!
//! A file that ends early (fewer frames than its header promised: truncated or corrupt) is one
//! [`SourceError::Truncated`]; after it the source loops or ends like a file that ended cleanly.

use super::{CameraHealth, CameraState, FrameInfo, FrameSource, Next, Shaper, SourceError};
use crate::image::BgrImage;
use opencv::core::Mat;
use opencv::prelude::*;
use opencv::videoio::{self, VideoCapture};
use std::path::{Path, PathBuf};

/// Frame rate assumed when the container does not say.
const DEFAULT_FPS: f64 = 25.0;

/// Frames a container's count may be off by before a short file counts as truncated.
const COUNT_SLACK: u64 = 2;

pub struct FileSource {
    path: PathBuf,
    name: String,
    looping: bool,
    shaper: Shaper,
    cap: VideoCapture,
    fps: f64,
    /// Frame count of the header, when it has one.
    expected: Option<u64>,
    /// Frames read in the current pass through the file.
    in_pass: u64,
    /// Index of the next frame, over all passes.
    index: u64,
    /// Timestamp of the current pass's first frame.
    pass_offset_s: f64,
    /// Timestamp (within the pass) of the last frame read.
    last_t_s: f64,
    mat: Mat,
    ended: bool,
    health: CameraHealth,
}

fn open_capture(path: &Path, name: &str) -> Result<VideoCapture, SourceError> {
    let err = |reason: String| SourceError::Open { source_name: name.to_string(), reason };
    if !path.is_file() {
        return Err(err("no such file".into()));
    }
    let text = path.to_str().ok_or_else(|| err("path is not valid UTF-8".into()))?;
    let cap = VideoCapture::from_file(text, videoio::CAP_FFMPEG).map_err(|e| err(e.message))?;
    if !cap.is_opened().map_err(|e| err(e.message))? {
        return Err(err("OpenCV could not open it (unknown format or corrupt header)".into()));
    }
    Ok(cap)
}

impl FileSource {
    /// Opens `path`; fails if it is missing or not a video OpenCV can decode.
    pub fn open(path: &Path, looping: bool, shaper: Shaper) -> Result<Self, SourceError> {
        let name = format!("file {}", path.display());
        let cap = open_capture(path, &name)?;
        let fps = cap.get(videoio::CAP_PROP_FPS).ok().filter(|f| f.is_finite() && *f > 0.0);
        if fps.is_none() {
            tracing::warn!("{name}: no frame rate in the container; playing at {DEFAULT_FPS} fps");
        }
        let count = cap.get(videoio::CAP_PROP_FRAME_COUNT).unwrap_or(-1.0);
        let expected = (count.is_finite() && count > 0.0).then_some(count as u64);
        Ok(Self {
            path: path.to_path_buf(),
            health: CameraHealth { source: name.clone(), ..Default::default() },
            name,
            looping,
            shaper,
            cap,
            fps: fps.unwrap_or(DEFAULT_FPS),
            expected,
            in_pass: 0,
            index: 0,
            pass_offset_s: 0.0,
            last_t_s: 0.0,
            mat: Mat::default(),
            ended: false,
        })
    }

    /// Frame count of the file's header, when known.
    pub fn expected_frames(&self) -> Option<u64> {
        self.expected
    }

    fn fail(&mut self, e: SourceError) -> SourceError {
        self.health.errors += 1;
        self.health.last_error = Some(e.to_string());
        e
    }

    /// The pass ended after `in_pass` frames: note a truncation, then start again or end.
    fn end_of_pass(&mut self) -> Result<(), SourceError> {
        let truncated = self.expected.filter(|&n| self.in_pass + COUNT_SLACK < n).map(|expected| SourceError::Truncated {
            source_name: self.name.clone(),
            read: self.in_pass,
            expected,
        });
        let reason = match &truncated {
            Some(e) => e.to_string(),
            None => format!("end of file after {} frames", self.in_pass),
        };
        if self.looping && self.in_pass > 0 {
            match open_capture(&self.path, &self.name) {
                Ok(cap) => {
                    self.cap = cap;
                    self.pass_offset_s += self.last_t_s + 1.0 / self.fps;
                    self.last_t_s = 0.0;
                    self.in_pass = 0;
                    self.health.loops += 1;
                }
                Err(e) => {
                    self.ended = true;
                    self.health.state = CameraState::Ended { reason: e.to_string() };
                    return Err(self.fail(e));
                }
            }
        } else {
            self.ended = true;
            self.health.state = CameraState::Ended { reason };
        }
        match truncated {
            Some(e) => Err(self.fail(e)),
            None => Ok(()),
        }
    }

    /// Reads (`decode`) or skips the next frame; `Ok(None)` at the end of a pass (the next call
    /// reads the next pass, or the source has ended).
    fn pull(&mut self, decode: bool) -> Result<Option<FrameInfo>, SourceError> {
        let frame = self.index;
        let got = if decode { self.cap.read(&mut self.mat) } else { self.cap.grab() };
        let got = got.map_err(|e| {
            SourceError::Frame { source_name: self.name.clone(), frame, reason: e.message }
        });
        let got = match got {
            Ok(g) => g && (!decode || !self.mat.empty()),
            Err(e) => {
                // A frame the decoder refused: skip it.
                self.index += 1;
                self.in_pass += 1;
                return Err(self.fail(e));
            }
        };
        if !got {
            self.end_of_pass()?;
            return Ok(None);
        }
        let pos_s = self.cap.get(videoio::CAP_PROP_POS_MSEC).unwrap_or(-1.0) / 1e3;
        let by_index = self.in_pass as f64 / self.fps;
        let t = if pos_s.is_finite() && pos_s >= 0.0 && (self.in_pass == 0 || pos_s > self.last_t_s) { pos_s } else { by_index };
        let t = if self.in_pass > 0 && t <= self.last_t_s { self.last_t_s + 1.0 / self.fps } else { t };
        self.last_t_s = t;
        self.index += 1;
        self.in_pass += 1;
        Ok(Some(FrameInfo { index: frame, t_s: self.pass_offset_s + t }))
    }
}

impl FrameSource for FileSource {
    fn clocked_fps(&self) -> Option<f64> {
        Some(self.fps)
    }

    fn next_frame(&mut self, want: u64, out: &mut BgrImage) -> Result<Next, SourceError> {
        // Skipping stops at an end (a loop restart counts as a frame boundary, not a frame).
        while self.index < want && !self.ended {
            if self.pull(false)?.is_none() {
                break;
            }
        }
        loop {
            if self.ended {
                return Ok(Next::Ended);
            }
            if let Some(info) = self.pull(true)? {
                let r = self.shaper.shape(&self.mat, out, &self.name, info.index);
                r.map_err(|e| self.fail(e))?;
                self.health.state = CameraState::Up;
                return Ok(Next::Frame(info));
            }
            // An empty pass of a looping file ends it (end_of_pass never loops a 0-frame pass).
        }
    }

    fn describe(&self) -> String {
        self.name.clone()
    }

    fn health(&self) -> CameraHealth {
        self.health.clone()
    }
}
