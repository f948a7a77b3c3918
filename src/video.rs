//! Video I/O through OpenCV: reading any `VideoCapture` source, writing AVI files and PNG images.
//!
//! This is the only place the frame loops meet OpenCV's `Mat` for I/O: frames are copied into
//! hybridcam's own [`BgrImage`]/[`GrayImage`] buffers so the rest of the code is plain Rust and
//! frames can cross threads.

use crate::image::{BgrImage, GrayImage};
use opencv::core::{Mat, Size, Vector, CV_8UC1, CV_8UC3};
use opencv::prelude::*;
use opencv::{imgcodecs, videoio};
use std::path::{Path, PathBuf};

/// What can go wrong reading or writing video and images. Every variant names the source or file.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    /// OpenCV could not open the source (missing file, unknown codec, bad URL).
    #[error("cannot open video source {source_name:?}: {reason}")]
    Open { source_name: String, reason: String },
    /// A frame could not be decoded.
    #[error("video source {source_name:?}: frame {frame}: {reason}")]
    Frame { source_name: String, frame: u64, reason: String },
    /// The source delivered fewer frames than its header promised.
    #[error("video source {source_name:?} ended after {read} of {expected} frames (truncated or corrupt)")]
    Truncated { source_name: String, read: u64, expected: u64 },
    /// A file could not be written.
    #[error("cannot write {path}: {reason}")]
    Write { path: PathBuf, reason: String },
    /// An image file could not be read.
    #[error("cannot read image {path}: {reason}")]
    ReadImage { path: PathBuf, reason: String },
}

fn cv_reason(e: opencv::Error) -> String {
    e.message
}

/// Reads frames from a file, an image sequence (`dir/%06d.png`) or a stream URL.
pub struct VideoReader {
    capture: videoio::VideoCapture,
    source_name: String,
    mat: Mat,
    frames_read: u64,
    expected_frames: Option<u64>,
}

impl VideoReader {
    /// Opens `source` with OpenCV's `VideoCapture` (any backend).
    pub fn open(source: &str) -> Result<Self, VideoError> {
        let open_err = |reason: String| VideoError::Open { source_name: source.to_string(), reason };
        let is_pattern = source.contains('%');
        if !is_pattern && !source.contains("://") && !Path::new(source).exists() {
            return Err(open_err("no such file".into()));
        }
        // Pick the backend ourselves: FFmpeg for files and streams, the image-sequence reader for
        // `%d` patterns; trying every backend (CAP_ANY) only adds confusing GStreamer warnings.
        let backend = if is_pattern { videoio::CAP_IMAGES } else { videoio::CAP_FFMPEG };
        let capture = videoio::VideoCapture::from_file(source, backend).map_err(|e| open_err(cv_reason(e)))?;
        if !capture.is_opened().map_err(|e| open_err(cv_reason(e)))? {
            return Err(open_err("OpenCV could not open it (unknown format, corrupt header or unreachable)".into()));
        }
        let count = capture.get(videoio::CAP_PROP_FRAME_COUNT).unwrap_or(-1.0);
        let expected_frames = (count.is_finite() && count > 0.0 && !source.contains("://")).then_some(count as u64);
        Ok(Self { capture, source_name: source.to_string(), mat: Mat::default(), frames_read: 0, expected_frames })
    }

    /// The source as given to [`VideoReader::open`].
    pub fn source_name(&self) -> &str {
        &self.source_name
    }

    /// Frame count from the container header, when it has one.
    pub fn expected_frames(&self) -> Option<u64> {
        self.expected_frames
    }

    /// Frames per second from the container, when known.
    pub fn fps(&self) -> Option<f64> {
        let f = self.capture.get(videoio::CAP_PROP_FPS).ok()?;
        (f.is_finite() && f > 0.0).then_some(f)
    }

    /// Frames read so far.
    pub fn frames_read(&self) -> u64 {
        self.frames_read
    }

    /// Reads the next frame into `out`. `Ok(false)` at a clean end of the source; an end well
    /// before the header's frame count is [`VideoError::Truncated`].
    pub fn read_bgr(&mut self, out: &mut BgrImage) -> Result<bool, VideoError> {
        let frame = self.frames_read;
        let got = self.capture.read(&mut self.mat).map_err(|e| self.frame_err(frame, cv_reason(e)))?;
        if !got || self.mat.empty() {
            if let Some(expected) = self.expected_frames {
                // Containers round their counts; allow a couple of frames of slack.
                if self.frames_read + 2 < expected {
                    return Err(VideoError::Truncated {
                        source_name: self.source_name.clone(),
                        read: self.frames_read,
                        expected,
                    });
                }
            }
            return Ok(false);
        }
        mat_to_bgr(&self.mat, out).map_err(|reason| self.frame_err(frame, reason))?;
        self.frames_read += 1;
        Ok(true)
    }

    fn frame_err(&self, frame: u64, reason: String) -> VideoError {
        VideoError::Frame { source_name: self.source_name.clone(), frame, reason }
    }
}

/// Copies an 8-bit 1- or 3-channel `Mat` into a [`BgrImage`] (grey is replicated).
pub fn mat_to_bgr(mat: &Mat, out: &mut BgrImage) -> Result<(), String> {
    let typ = mat.typ();
    let (w, h) = (mat.cols().max(0) as usize, mat.rows().max(0) as usize);
    if w == 0 || h == 0 {
        return Err("empty frame".into());
    }
    let owned;
    let mat = if mat.is_continuous() {
        mat
    } else {
        owned = mat.try_clone().map_err(cv_reason)?;
        &owned
    };
    let bytes = mat.data_bytes().map_err(cv_reason)?;
    out.width = w;
    out.height = h;
    out.data.resize(w * h * 3, 0);
    if typ == CV_8UC3 {
        out.data.copy_from_slice(&bytes[..w * h * 3]);
    } else if typ == CV_8UC1 {
        for (o, &g) in out.data.chunks_exact_mut(3).zip(&bytes[..w * h]) {
            o.fill(g);
        }
    } else {
        return Err(format!("unsupported pixel type {typ} (expected 8-bit grey or BGR)"));
    }
    Ok(())
}

/// Builds a `CV_8UC3` `Mat` holding a copy of `img`.
pub fn bgr_to_mat(img: &BgrImage) -> Result<Mat, opencv::Error> {
    let flat = Mat::new_rows_cols_with_data(1, (img.width * img.height * 3) as i32, &img.data)?;
    let shaped = flat.reshape(3, img.height as i32)?;
    shaped.try_clone()
}

/// Builds a `CV_8UC1` `Mat` holding a copy of `img`.
pub fn gray_to_mat(img: &GrayImage) -> Result<Mat, opencv::Error> {
    let m = Mat::new_rows_cols_with_data(img.height as i32, img.width as i32, &img.data)?;
    m.try_clone()
}

/// The codecs hybridcam writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Codec {
    /// Motion-JPEG in AVI: plays everywhere and encodes deterministically, so two renders of one
    /// seed give identical files (the simulator's renders).
    Mjpg,
    /// VP8 in WebM: royalty-free, every browser plays it, but slow to encode on noisy frames.
    Vp8,
    /// H.264 in MP4 (x264 through OpenCV's FFmpeg backend): what browsers play, and the fastest
    /// of the browser-playable codecs here (the recorded clips).
    H264,
}

impl Codec {
    fn fourcc(self) -> opencv::Result<i32> {
        match self {
            Codec::Mjpg => videoio::VideoWriter::fourcc('M', 'J', 'P', 'G'),
            Codec::Vp8 => videoio::VideoWriter::fourcc('V', 'P', '8', '0'),
            Codec::H264 => videoio::VideoWriter::fourcc('a', 'v', 'c', '1'),
        }
    }

    /// The file extension OpenCV picks the container from.
    pub fn extension(self) -> &'static str {
        match self {
            Codec::Mjpg => "avi",
            Codec::Vp8 => "webm",
            Codec::H264 => "mp4",
        }
    }
}

/// Writes a video file frame by frame.
pub struct VideoFileWriter {
    writer: videoio::VideoWriter,
    path: PathBuf,
    size: (usize, usize),
}

impl VideoFileWriter {
    /// Creates `path` for `width` x `height` colour frames at `fps`. The container comes from the
    /// extension, which must suit the codec ([`Codec::extension`]).
    pub fn create(path: &Path, width: usize, height: usize, fps: f64, codec: Codec) -> Result<Self, VideoError> {
        let err = |reason: String| VideoError::Write { path: path.to_path_buf(), reason };
        let name = path.to_str().ok_or_else(|| err("path is not valid UTF-8".into()))?;
        let fourcc = codec.fourcc().map_err(|e| err(cv_reason(e)))?;
        let size = Size::new(width as i32, height as i32);
        let writer = videoio::VideoWriter::new(name, fourcc, fps, size, true).map_err(|e| err(cv_reason(e)))?;
        if !writer.is_opened().map_err(|e| err(cv_reason(e)))? {
            return Err(err(format!("OpenCV could not create the file (folder missing or no {codec:?} encoder)")));
        }
        Ok(Self { writer, path: path.to_path_buf(), size: (width, height) })
    }

    /// Appends one frame; it must have the size given at creation.
    pub fn write(&mut self, frame: &BgrImage) -> Result<(), VideoError> {
        let err = |reason: String| VideoError::Write { path: self.path.clone(), reason };
        check_frame_size(&self.path, self.size, frame)?;
        let mat = bgr_to_mat(frame).map_err(|e| err(cv_reason(e)))?;
        self.writer.write(&mat).map_err(|e| err(cv_reason(e)))
    }

    /// Flushes and closes the file.
    pub fn finish(mut self) -> Result<(), VideoError> {
        let path = self.path.clone();
        self.writer.release().map_err(|e| VideoError::Write { path, reason: cv_reason(e) })
    }
}

/// A video file takes frames of the size it was created with only.
fn check_frame_size(path: &Path, size: (usize, usize), frame: &BgrImage) -> Result<(), VideoError> {
    if (frame.width, frame.height) == size {
        return Ok(());
    }
    Err(VideoError::Write {
        path: path.to_path_buf(),
        reason: format!("frame is {}x{}, the video is {}x{}", frame.width, frame.height, size.0, size.1),
    })
}

/// Writes H.264 MP4 through an `ffmpeg` child process: raw BGR frames go to its stdin, x264 with
/// the `ultrafast` preset encodes them, and `+faststart` puts the index first so a browser starts
/// playing before the whole file has arrived. OpenCV's own FFmpeg writer takes no encoder options
/// in Debian's build, and its default x264 / VP8 settings are several times too slow for 25 fps at
/// 1024x768 on this class of machine (`cargo bench --bench ptz -- record`).
pub struct FfmpegWriter {
    child: std::process::Child,
    stdin: Option<std::process::ChildStdin>,
    path: PathBuf,
    size: (usize, usize),
}

impl FfmpegWriter {
    /// True when `program -version` runs: the encoder is there.
    pub fn available(program: &Path) -> bool {
        std::process::Command::new(program)
            .arg("-version")
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    }

    /// Starts `program` writing `path` (an `.mp4`) from `width` x `height` frames at `fps`.
    pub fn create(program: &Path, path: &Path, width: usize, height: usize, fps: f64) -> Result<Self, VideoError> {
        use std::process::{Command, Stdio};
        let err = |reason: String| VideoError::Write { path: path.to_path_buf(), reason };
        if width == 0 || height == 0 || width % 2 == 1 || height % 2 == 1 {
            return Err(err(format!("H.264 (yuv420p) needs even, non-zero frame sizes, not {width}x{height}")));
        }
        let mut child = Command::new(program)
            .args(["-hide_banner", "-nostdin", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "bgr24"])
            .args(["-s", &format!("{width}x{height}"), "-r", &format!("{fps}"), "-i", "pipe:0", "-an"])
            .args(["-c:v", "libx264", "-preset", "ultrafast", "-crf", "23", "-pix_fmt", "yuv420p"])
            .args(["-movflags", "+faststart", "-f", "mp4"])
            .arg(path)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| err(format!("cannot start {}: {e}", program.display())))?;
        let stdin = child.stdin.take();
        Ok(Self { child, stdin, path: path.to_path_buf(), size: (width, height) })
    }

    /// Appends one frame; it must have the size given at creation.
    pub fn write(&mut self, frame: &BgrImage) -> Result<(), VideoError> {
        use std::io::Write;
        check_frame_size(&self.path, self.size, frame)?;
        let written = match self.stdin.as_mut() {
            Some(stdin) => stdin.write_all(&frame.data),
            None => Err(std::io::Error::new(std::io::ErrorKind::BrokenPipe, "encoder input closed")),
        };
        written.map_err(|e| {
            self.stdin = None;
            VideoError::Write { path: self.path.clone(), reason: format!("ffmpeg stopped taking frames: {e}{}", self.stderr_tail()) }
        })
    }

    /// Closes the input and waits for ffmpeg to finish the file.
    pub fn finish(mut self) -> Result<(), VideoError> {
        self.stdin = None;
        let status = self.child.wait().map_err(|e| VideoError::Write { path: self.path.clone(), reason: format!("ffmpeg: {e}") })?;
        if status.success() {
            Ok(())
        } else {
            Err(VideoError::Write { path: self.path.clone(), reason: format!("ffmpeg exited with {status}{}", self.stderr_tail()) })
        }
    }

    /// What ffmpeg said on stderr (after it has exited or closed it), for error messages.
    fn stderr_tail(&mut self) -> String {
        use std::io::Read;
        let mut text = String::new();
        if let Some(mut e) = self.child.stderr.take() {
            let _ = self.child.wait();
            let _ = e.read_to_string(&mut text);
        }
        let text = text.trim();
        if text.is_empty() { String::new() } else { format!(": {}", text.lines().last().unwrap_or(text)) }
    }
}

impl Drop for FfmpegWriter {
    fn drop(&mut self) {
        self.stdin = None;
        let _ = self.child.wait();
    }
}

fn imwrite(path: &Path, mat: &Mat) -> Result<(), VideoError> {
    let err = |reason: String| VideoError::Write { path: path.to_path_buf(), reason };
    let name = path.to_str().ok_or_else(|| err("path is not valid UTF-8".into()))?;
    let ok = imgcodecs::imwrite(name, mat, &Vector::new()).map_err(|e| err(cv_reason(e)))?;
    if ok {
        Ok(())
    } else {
        Err(err("OpenCV refused to write it (unknown extension or folder missing)".into()))
    }
}

/// Writes a greyscale image (format from the extension, e.g. `.png`).
pub fn write_gray(path: &Path, img: &GrayImage) -> Result<(), VideoError> {
    let mat = gray_to_mat(img).map_err(|e| VideoError::Write { path: path.to_path_buf(), reason: cv_reason(e) })?;
    imwrite(path, &mat)
}

/// Writes a colour image (format from the extension, e.g. `.png`, `.jpg`).
pub fn write_bgr(path: &Path, img: &BgrImage) -> Result<(), VideoError> {
    let mat = bgr_to_mat(img).map_err(|e| VideoError::Write { path: path.to_path_buf(), reason: cv_reason(e) })?;
    imwrite(path, &mat)
}

/// Reads an image file as colour (grey files are replicated to three channels).
pub fn read_bgr(path: &Path) -> Result<BgrImage, VideoError> {
    let err = |reason: String| VideoError::ReadImage { path: path.to_path_buf(), reason };
    let name = path.to_str().ok_or_else(|| err("path is not valid UTF-8".into()))?;
    let mat = imgcodecs::imread(name, imgcodecs::IMREAD_COLOR).map_err(|e| err(cv_reason(e)))?;
    if mat.empty() {
        return Err(err("missing, unreadable or not an image".into()));
    }
    let mut out = BgrImage::new(0, 0);
    mat_to_bgr(&mat, &mut out).map_err(err)?;
    Ok(out)
}

/// Reads an image file as 8-bit greyscale (as stored: no colour conversion for grey files).
pub fn read_gray(path: &Path) -> Result<GrayImage, VideoError> {
    let err = |reason: String| VideoError::ReadImage { path: path.to_path_buf(), reason };
    let name = path.to_str().ok_or_else(|| err("path is not valid UTF-8".into()))?;
    let mat = imgcodecs::imread(name, imgcodecs::IMREAD_GRAYSCALE).map_err(|e| err(cv_reason(e)))?;
    if mat.empty() {
        return Err(err("missing, unreadable or not an image".into()));
    }
    let (w, h) = (mat.cols() as usize, mat.rows() as usize);
    let mat = if mat.is_continuous() { mat } else { mat.try_clone().map_err(|e| err(cv_reason(e)))? };
    let bytes = mat.data_bytes().map_err(|e| err(cv_reason(e)))?;
    Ok(GrayImage { width: w, height: h, data: bytes[..w * h].to_vec() })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn test_image(w: usize, h: usize) -> BgrImage {
        let mut im = BgrImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                im.set(x, y, [(x * 7) as u8, (y * 5) as u8, ((x + y) * 3) as u8]);
            }
        }
        im
    }

    #[test]
    fn png_round_trip_is_lossless() {
        let dir = tempfile::tempdir().unwrap();
        let im = test_image(37, 21);
        let p = dir.path().join("a.png");
        write_bgr(&p, &im).unwrap();
        assert_eq!(read_bgr(&p).unwrap(), im);
        let g = im.to_gray();
        let q = dir.path().join("g.png");
        write_gray(&q, &g).unwrap();
        assert_eq!(read_gray(&q).unwrap(), g);
    }

    #[test]
    fn avi_round_trip_keeps_size_and_count() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("v.avi");
        let mut w = VideoFileWriter::create(&p, 64, 48, 25.0, Codec::Mjpg).unwrap();
        for _ in 0..5 {
            w.write(&test_image(64, 48)).unwrap();
        }
        assert!(w.write(&test_image(10, 10)).is_err());
        w.finish().unwrap();
        let mut r = VideoReader::open(p.to_str().unwrap()).unwrap();
        let mut f = BgrImage::new(0, 0);
        let mut n = 0;
        while r.read_bgr(&mut f).unwrap() {
            assert_eq!((f.width, f.height), (64, 48));
            n += 1;
        }
        assert_eq!(n, 5);
    }

    #[test]
    fn missing_and_corrupt_sources_name_the_file() {
        let e = VideoReader::open("/nonexistent/x.avi").err().unwrap().to_string();
        assert!(e.contains("/nonexistent/x.avi"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("junk.avi");
        std::fs::write(&p, b"RIFF not really a video at all").unwrap();
        let e = VideoReader::open(p.to_str().unwrap()).err().unwrap().to_string();
        assert!(e.contains("junk.avi"), "{e}");
    }
}
