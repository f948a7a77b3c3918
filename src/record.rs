//! Clips of followed targets: every PTZ frame taken while the PTZ follows one object is written,
//! at the PTZ camera's full resolution, to an H.264 MP4 file a browser plays, with a small JSON
//! sidecar (track id, class, start/end times, frame counts).
//!
//! Encoding is slow next to the PTZ loop, so it runs on its own thread ([`Recorder`]) behind a bounded queue: the PTZ actor hands
//! frames over and never waits for the encoder ([`RecorderMode::Live`]); frames the encoder could
//! not take are counted in the sidecar. A clip is written under a hidden name (leading dot, which
//! the recordings endpoint never lists or serves) and renamed when it is complete, so an operator
//! never sees a half-written file; [`Recorder::finish`] ends the open clip, which is how shutdown
//! finishes clips.

use crate::class::ObjectClass;
use crate::image::BgrImage;
use crate::video::{Codec, FfmpegWriter, VideoError, VideoFileWriter};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::thread::JoinHandle;
use std::time::{SystemTime, UNIX_EPOCH};
use thiserror::Error;

/// Frames waiting for the encoder before new ones are dropped (about two seconds at 25 fps).
const QUEUE_FRAMES: usize = 50;

/// What can go wrong recording clips. Every variant names the file or folder.
#[derive(Debug, Error)]
pub enum RecordError {
    /// The recordings folder cannot be created or written.
    #[error("recordings folder {path}: {source}")]
    Folder {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The video file could not be created or a frame not written.
    #[error(transparent)]
    Video(#[from] VideoError),
    /// The finished clip could not be renamed into place or its sidecar written.
    #[error("clip {path}: {source}")]
    Finish {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The recorder thread could not be started or has died.
    #[error("recorder thread: {0}")]
    Thread(String),
}

/// Whether the caller may wait for the encoder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecorderMode {
    /// The live service: a full queue drops the frame (counted), the PTZ loop never waits.
    Live,
    /// Lockstep runs and tests: every frame is written, the caller waits when the queue is full,
    /// so the clip is the same whatever else the machine is doing.
    Lossless,
}

/// How clips are encoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ClipEncoder {
    /// An `ffmpeg` program (x264, ultrafast): keeps up with 25 fps at 1024x768.
    Ffmpeg(PathBuf),
    /// OpenCV's own H.264 writer: needs no other program, but is several times slower, so a live
    /// clip drops frames (counted in its sidecar).
    OpenCv,
}

impl ClipEncoder {
    /// `ffmpeg` from `PATH` when it runs, else OpenCV.
    pub fn detect() -> ClipEncoder {
        let ffmpeg = PathBuf::from("ffmpeg");
        if FfmpegWriter::available(&ffmpeg) {
            ClipEncoder::Ffmpeg(ffmpeg)
        } else {
            ClipEncoder::OpenCv
        }
    }
}

/// The JSON sidecar written beside each clip (`<clip>.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClipMeta {
    /// File name of the video, in the same folder.
    pub video: String,
    /// The omni track the follow began on (a follow handed over to a new track on its object
    /// stays in one clip under its first track).
    pub track_id: u64,
    /// The followed object's class when the clip started.
    pub class: ObjectClass,
    /// Service time (seconds since the run started) of the first and last frame.
    pub start_s: f64,
    pub end_s: f64,
    /// Wall-clock start, seconds since the Unix epoch.
    pub started_unix_s: u64,
    pub frames: u64,
    /// Frames the encoder could not keep up with (not in the video).
    pub dropped_frames: u64,
    pub width: usize,
    pub height: usize,
    pub fps: f64,
    /// Why the clip ended: the follow job ended, the clip reached its maximum length, shutdown.
    pub end_reason: String,
}

/// What [`Recorder::finish`] reports.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecorderReport {
    /// Clips completed (renamed into place with their sidecar).
    pub clips: u64,
    /// Clips lost to an error (logged; the service carried on).
    pub failed: u64,
}

enum Msg {
    Begin { track_id: u64, class: ObjectClass, t_s: f64 },
    Frame { t_s: f64, image: BgrImage },
    /// Frames dropped since the last message.
    Dropped(u64),
    End { reason: String },
}

/// The PTZ actor's side of the recorder: one clip at a time.
pub struct Recorder {
    tx: Option<SyncSender<Msg>>,
    thread: Option<JoinHandle<RecorderReport>>,
    mode: RecorderMode,
    /// The clip being recorded: (track id, service time of its first frame).
    open: Option<(u64, f64)>,
    dropped: u64,
    max_clip_s: f64,
}

impl Recorder {
    /// Starts the encoder thread writing into `dir` (created if missing) at `fps`. Clips longer
    /// than `max_clip_s` are closed and a new one is started for the same target, so one long
    /// follow never becomes one unbounded file.
    pub fn start(dir: &Path, fps: f64, max_clip_s: f64, mode: RecorderMode, encoder: ClipEncoder) -> Result<Recorder, RecordError> {
        Self::start_with_budget(dir, fps, max_clip_s, mode, encoder, u64::MAX)
    }

    /// As [`Recorder::start`], keeping the clips (with their sidecars) within `max_bytes`: after
    /// each clip the oldest are deleted until the rest fit, so a site's disk never fills up.
    pub fn start_with_budget(
        dir: &Path,
        fps: f64,
        max_clip_s: f64,
        mode: RecorderMode,
        encoder: ClipEncoder,
        max_bytes: u64,
    ) -> Result<Recorder, RecordError> {
        std::fs::create_dir_all(dir).map_err(|source| RecordError::Folder { path: dir.to_path_buf(), source })?;
        let (tx, rx) = mpsc::sync_channel(QUEUE_FRAMES);
        let dir = dir.to_path_buf();
        let thread = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || encode_clips(&dir, fps, &encoder, max_bytes, rx))
            .map_err(|e| RecordError::Thread(e.to_string()))?;
        Ok(Recorder { tx: Some(tx), thread: Some(thread), mode, open: None, dropped: 0, max_clip_s })
    }

    /// The track whose clip is open.
    pub fn recording(&self) -> Option<u64> {
        self.open.map(|(id, _)| id)
    }

    /// One PTZ frame at service time `t_s`. `following`: the track the PTZ follows now (with its
    /// class), or `None`; opens, closes and switches clips as the follow job changes.
    pub fn frame(&mut self, t_s: f64, following: Option<(u64, ObjectClass)>, image: &BgrImage) {
        match (self.open, following) {
            (Some((open, since)), Some((id, class))) if open == id => {
                if t_s - since >= self.max_clip_s {
                    self.end("maximum clip length");
                    self.begin(id, class, t_s);
                }
            }
            (Some(_), Some((id, class))) => {
                self.end("the PTZ took another target");
                self.begin(id, class, t_s);
            }
            (Some(_), None) => {
                self.end("follow ended");
                return;
            }
            (None, Some((id, class))) => self.begin(id, class, t_s),
            (None, None) => return,
        }
        self.send_frame(t_s, image);
    }

    fn begin(&mut self, track_id: u64, class: ObjectClass, t_s: f64) {
        self.open = Some((track_id, t_s));
        self.control(Msg::Begin { track_id, class, t_s });
    }

    /// Closes the open clip, if any.
    pub fn end(&mut self, reason: &str) {
        if self.open.take().is_some() {
            self.flush_dropped();
            self.control(Msg::End { reason: reason.to_string() });
        }
    }

    /// Control messages are never dropped: waiting for one queue slot costs at most one frame's
    /// encoding, once per clip.
    fn control(&mut self, msg: Msg) {
        if let Some(tx) = &self.tx {
            if tx.send(msg).is_err() {
                tracing::error!("recorder thread has stopped; clips are no longer recorded");
                self.tx = None;
            }
        }
    }

    fn flush_dropped(&mut self) {
        if self.dropped > 0 {
            let n = std::mem::take(&mut self.dropped);
            self.control(Msg::Dropped(n));
        }
    }

    fn send_frame(&mut self, t_s: f64, image: &BgrImage) {
        let Some(tx) = &self.tx else { return };
        let msg = Msg::Frame { t_s, image: image.clone() };
        let result = match self.mode {
            RecorderMode::Lossless => tx.send(msg).map_err(|_| ()),
            RecorderMode::Live => match tx.try_send(msg) {
                Ok(()) => Ok(()),
                Err(TrySendError::Full(_)) => {
                    self.dropped += 1;
                    Ok(())
                }
                Err(TrySendError::Disconnected(_)) => Err(()),
            },
        };
        if result.is_err() {
            tracing::error!("recorder thread has stopped; clips are no longer recorded");
            self.tx = None;
        }
    }

    /// Ends the open clip ("shutdown") and waits until everything queued is written.
    pub fn finish(mut self) -> Result<RecorderReport, RecordError> {
        self.end("shutdown");
        self.tx = None;
        match self.thread.take() {
            Some(h) => h.join().map_err(|_| RecordError::Thread("the recorder thread panicked".into())),
            None => Ok(RecorderReport::default()),
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        // Closing the channel lets the thread finish the clip it has; nobody waits for it here.
        self.end("shutdown");
    }
}

enum ClipWriter {
    Ffmpeg(FfmpegWriter),
    OpenCv(VideoFileWriter),
}

impl ClipWriter {
    fn create(encoder: &ClipEncoder, path: &Path, width: usize, height: usize, fps: f64) -> Result<Self, VideoError> {
        Ok(match encoder {
            ClipEncoder::Ffmpeg(program) => ClipWriter::Ffmpeg(FfmpegWriter::create(program, path, width, height, fps)?),
            ClipEncoder::OpenCv => ClipWriter::OpenCv(VideoFileWriter::create(path, width, height, fps, Codec::H264)?),
        })
    }

    fn write(&mut self, image: &BgrImage) -> Result<(), VideoError> {
        match self {
            ClipWriter::Ffmpeg(w) => w.write(image),
            ClipWriter::OpenCv(w) => w.write(image),
        }
    }

    fn finish(self) -> Result<(), VideoError> {
        match self {
            ClipWriter::Ffmpeg(w) => w.finish(),
            ClipWriter::OpenCv(w) => w.finish(),
        }
    }
}

/// A clip being written.
struct OpenClip {
    writer: Option<ClipWriter>,
    part: PathBuf,
    meta: ClipMeta,
    /// A frame failed to write: the rest of the clip is dropped (one error logged, not one per frame).
    failed: bool,
}

/// The recorder thread: writes clips until the channel closes.
fn encode_clips(dir: &Path, fps: f64, encoder: &ClipEncoder, max_bytes: u64, rx: Receiver<Msg>) -> RecorderReport {
    let mut report = RecorderReport::default();
    let mut clip: Option<OpenClip> = None;
    let close = |clip: &mut Option<OpenClip>, reason: &str, report: &mut RecorderReport| {
        if let Some(c) = clip.take() {
            match close_clip(dir, c, reason) {
                Ok(Some(meta)) => {
                    tracing::info!("recorded {} ({} frames, track {})", meta.video, meta.frames, meta.track_id);
                    report.clips += 1;
                    match enforce_budget(dir, max_bytes) {
                        Ok(0) => {}
                        Ok(n) => tracing::info!("recordings over {} MB: deleted the {n} oldest clips", max_bytes >> 20),
                        Err(e) => tracing::warn!("recordings folder {}: {e}", dir.display()),
                    }
                }
                Ok(None) => {}
                Err(e) => {
                    tracing::error!("{e}");
                    report.failed += 1;
                }
            }
        }
    };
    for msg in rx {
        match msg {
            Msg::Begin { track_id, class, t_s } => {
                close(&mut clip, "the PTZ took another target", &mut report);
                clip = Some(new_clip(dir, track_id, class, t_s, fps));
            }
            Msg::Frame { t_s, image } => {
                let Some(c) = clip.as_mut() else { continue };
                if c.failed {
                    c.meta.dropped_frames += 1;
                    continue;
                }
                if let Err(e) = write_frame(c, encoder, &image) {
                    tracing::error!("{e}; the rest of this clip is not recorded");
                    c.failed = true;
                    c.meta.dropped_frames += 1;
                    continue;
                }
                c.meta.frames += 1;
                c.meta.end_s = t_s;
            }
            Msg::Dropped(n) => {
                if let Some(c) = clip.as_mut() {
                    c.meta.dropped_frames += n;
                }
            }
            Msg::End { reason } => close(&mut clip, &reason, &mut report),
        }
    }
    close(&mut clip, "shutdown", &mut report);
    report
}

fn new_clip(dir: &Path, track_id: u64, class: ObjectClass, t_s: f64, fps: f64) -> OpenClip {
    let started_unix_s = SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs());
    // Service time in milliseconds keeps names unique within one run and sorted by time.
    let video = format!(
        "follow_{started_unix_s}_{:09}ms_track{track_id}_{}.{}",
        (t_s * 1000.0).round() as u64,
        class.name(),
        Codec::H264.extension()
    );
    let part = dir.join(format!(".part-{video}"));
    let meta = ClipMeta {
        video,
        track_id,
        class,
        start_s: t_s,
        end_s: t_s,
        started_unix_s,
        frames: 0,
        dropped_frames: 0,
        width: 0,
        height: 0,
        fps,
        end_reason: String::new(),
    };
    OpenClip { writer: None, part, meta, failed: false }
}

/// The writer is opened on the first frame, which gives the size.
fn write_frame(c: &mut OpenClip, encoder: &ClipEncoder, image: &BgrImage) -> Result<(), RecordError> {
    if c.writer.is_none() {
        c.writer = Some(ClipWriter::create(encoder, &c.part, image.width, image.height, c.meta.fps)?);
        c.meta.width = image.width;
        c.meta.height = image.height;
    }
    match c.writer.as_mut() {
        Some(w) => Ok(w.write(image)?),
        None => Ok(()),
    }
}

/// Finishes the file, renames it into place and writes the sidecar. A clip without frames leaves
/// nothing behind (`Ok(None)`).
fn close_clip(dir: &Path, mut c: OpenClip, reason: &str) -> Result<Option<ClipMeta>, RecordError> {
    let Some(writer) = c.writer.take() else {
        return Ok(None);
    };
    if let Err(e) = writer.finish() {
        // A broken file helps nobody; the error is logged by the caller.
        let _ = std::fs::remove_file(&c.part);
        return Err(e.into());
    }
    c.meta.end_reason = reason.to_string();
    let video = dir.join(&c.meta.video);
    std::fs::rename(&c.part, &video).map_err(|source| RecordError::Finish { path: video.clone(), source })?;
    let sidecar = sidecar_path(&video);
    let json = serde_json::to_vec_pretty(&c.meta).map_err(|e| RecordError::Finish { path: sidecar.clone(), source: e.into() })?;
    std::fs::write(&sidecar, json).map_err(|source| RecordError::Finish { path: sidecar, source })?;
    Ok(Some(c.meta))
}

/// Deletes the oldest clips of `dir` (by modification time, then name) with their sidecars until the clips and sidecars together take at most `max_bytes`. Only this recorder's
/// complete clips (`follow_*.mp4`) are counted or touched. Returns how many clips went.
fn enforce_budget(dir: &Path, max_bytes: u64) -> std::io::Result<usize> {
    let mut clips: Vec<(SystemTime, String, u64)> = Vec::new();
    for e in std::fs::read_dir(dir)? {
        let e = e?;
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with("follow_") && name.ends_with(".mp4") {
            let sidecar = std::fs::metadata(sidecar_path(&e.path())).map_or(0, |m| m.len());
            let meta = e.metadata()?;
            clips.push((meta.modified().unwrap_or(UNIX_EPOCH), name, meta.len() + sidecar));
        }
    }
    clips.sort();
    let mut total: u64 = clips.iter().map(|c| c.2).sum();
    let mut deleted = 0;
    for (_, name, bytes) in &clips {
        // The newest clip always stays, even alone over the budget.
        if total <= max_bytes || deleted + 1 == clips.len() {
            break;
        }
        let video = dir.join(name);
        std::fs::remove_file(&video)?;
        let _ = std::fs::remove_file(sidecar_path(&video));
        total -= bytes;
        deleted += 1;
    }
    Ok(deleted)
}

/// `clip.mp4` → `clip.json`.
pub fn sidecar_path(video: &Path) -> PathBuf {
    video.with_extension("json")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(v: u8) -> BgrImage {
        let mut img = BgrImage::new(64, 48);
        for y in 0..48 {
            for x in 0..64 {
                img.set(x, y, [v, (x * 4) as u8, (y * 5) as u8]);
            }
        }
        img
    }

    fn clips(dir: &Path) -> Vec<ClipMeta> {
        let mut out: Vec<ClipMeta> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "json"))
            .map(|p| serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap())
            .collect();
        out.sort_by(|a, b| a.start_s.total_cmp(&b.start_s));
        out
    }

    /// Both encoders, when this machine has ffmpeg (CI installs it).
    fn encoders() -> Vec<ClipEncoder> {
        let mut e = vec![ClipEncoder::OpenCv];
        match ClipEncoder::detect() {
            ClipEncoder::OpenCv => println!("ffmpeg not found: only OpenCV's encoder is tested"),
            ffmpeg => e.push(ffmpeg),
        }
        e
    }

    #[test]
    fn one_clip_per_follow_with_sidecar_and_playable_video() {
        for encoder in encoders() {
            one_clip_per_follow(encoder);
        }
    }

    fn one_clip_per_follow(encoder: ClipEncoder) {
        let dir = tempfile::tempdir().unwrap();
        let mut r = Recorder::start(dir.path(), 25.0, 60.0, RecorderMode::Lossless, encoder.clone()).unwrap();
        let car = Some((7, ObjectClass::Car));
        for i in 0..30u8 {
            let following = if (5..20).contains(&i) { car } else { None };
            r.frame(f64::from(i) * 0.04, following, &frame(i * 8));
        }
        r.frame(1.2, Some((9, ObjectClass::Pedestrian)), &frame(1));
        r.frame(1.24, Some((9, ObjectClass::Pedestrian)), &frame(2));
        let report = r.finish().unwrap();
        assert_eq!(report, RecorderReport { clips: 2, failed: 0 });
        let metas = clips(dir.path());
        assert_eq!(metas.len(), 2);
        let (a, b) = (&metas[0], &metas[1]);
        assert_eq!((a.track_id, a.class, a.frames, a.dropped_frames), (7, ObjectClass::Car, 15, 0));
        assert!((a.start_s - 0.2).abs() < 1e-9 && (a.end_s - 0.76).abs() < 1e-9, "{a:?}");
        assert_eq!(a.end_reason, "follow ended");
        assert_eq!((b.track_id, b.frames, b.end_reason.as_str()), (9, 2, "shutdown"));
        // The video decodes, with every frame, at the recorded size.
        let mut reader = crate::video::VideoReader::open(dir.path().join(&a.video).to_str().unwrap()).unwrap();
        let mut img = BgrImage::new(0, 0);
        let mut n = 0;
        while reader.read_bgr(&mut img).unwrap() {
            assert_eq!((img.width, img.height), (64, 48));
            n += 1;
        }
        assert_eq!(n, 15, "{encoder:?}");
        // Nothing half-written is left behind.
        let hidden = std::fs::read_dir(dir.path()).unwrap().filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().starts_with('.')).count();
        assert_eq!(hidden, 0);
    }

    #[test]
    fn long_follows_are_split_at_the_maximum_length() {
        let dir = tempfile::tempdir().unwrap();
        let mut r = Recorder::start(dir.path(), 25.0, 1.0, RecorderMode::Lossless, ClipEncoder::detect()).unwrap();
        for i in 0..60 {
            r.frame(f64::from(i) * 0.04, Some((3, ObjectClass::Van)), &frame(9));
        }
        assert_eq!(r.finish().unwrap().clips, 3);
        let frames: Vec<u64> = clips(dir.path()).iter().map(|m| m.frames).collect();
        assert_eq!(frames, vec![25, 25, 10]);
    }

    #[test]
    fn the_oldest_clips_go_when_the_budget_is_exceeded() {
        let dir = tempfile::tempdir().unwrap();
        // Three earlier clips of 1000 bytes each (+ sidecars) and an unrelated file.
        for (k, t) in ["follow_100_", "follow_200_", "follow_300_"].iter().enumerate() {
            let video = dir.path().join(format!("{t}x.mp4"));
            std::fs::write(&video, vec![0u8; 1000]).unwrap();
            std::fs::write(dir.path().join(format!("{t}x.json")), b"{}").unwrap();
            let when = UNIX_EPOCH + std::time::Duration::from_secs(1_000_000 + 100 * k as u64);
            std::fs::File::options().write(true).open(&video).unwrap().set_modified(when).unwrap();
        }
        std::fs::write(dir.path().join("notes.txt"), vec![0u8; 5000]).unwrap();
        assert_eq!(enforce_budget(dir.path(), 2100).unwrap(), 1);
        let mut left: Vec<String> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        left.sort();
        assert_eq!(left, ["follow_200_x.json", "follow_200_x.mp4", "follow_300_x.json", "follow_300_x.mp4", "notes.txt"]);
        // The newest stays even when it alone is over the budget.
        assert_eq!(enforce_budget(dir.path(), 10).unwrap(), 1);
        assert!(dir.path().join("follow_300_x.mp4").exists());
        // Through the recorder: a tiny budget keeps only the newest clip.
        let mut r = Recorder::start_with_budget(dir.path(), 25.0, 60.0, RecorderMode::Lossless, ClipEncoder::OpenCv, 10).unwrap();
        for i in 0..10 {
            r.frame(f64::from(i) * 0.04, Some((1, ObjectClass::Car)), &frame(3));
        }
        r.frame(0.4, None, &frame(3));
        assert_eq!(r.finish().unwrap().clips, 1);
        let mp4s: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".mp4"))
            .collect();
        assert_eq!(mp4s.len(), 1);
        assert!(mp4s[0].contains("_track1_car"), "the new clip stays: {mp4s:?}");
    }

    #[test]
    fn an_unwritable_folder_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("not-a-folder");
        std::fs::write(&file, b"x").unwrap();
        let err = Recorder::start(&file.join("rec"), 25.0, 60.0, RecorderMode::Live, ClipEncoder::OpenCv).err().unwrap();
        assert!(err.to_string().contains("not-a-folder"), "{err}");
    }

    #[test]
    fn an_encoder_that_fails_loses_that_clip_only() {
        let dir = tempfile::tempdir().unwrap();
        // A program that exits at once: the clip fails, the recorder reports it and carries on.
        let broken = ClipEncoder::Ffmpeg(PathBuf::from("false"));
        let mut r = Recorder::start(dir.path(), 25.0, 60.0, RecorderMode::Lossless, broken).unwrap();
        for i in 0..10 {
            r.frame(f64::from(i) * 0.04, Some((1, ObjectClass::Car)), &frame(3));
        }
        assert_eq!(r.finish().unwrap(), RecorderReport { clips: 0, failed: 1 });
        assert!(clips(dir.path()).is_empty());
    }
}
