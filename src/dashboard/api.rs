//! JSON API handlers (documented in docs/api.md).

use super::error::{ApiError, ApiJson};
use super::hub::{Hub, PtzCommand, PtzRequest, PtzSnapshot};
use crate::class::ObjectClass;
use axum::body::{Body, Bytes};
use axum::extract::{Path, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Deserializer, Serialize};
use serde_json::{json, Value};
use std::path::PathBuf;
use std::time::{Duration, UNIX_EPOCH};
use crate::record::{sidecar_path, ClipMeta};
use tokio::io::{AsyncReadExt, AsyncSeekExt};
use tokio::sync::{mpsc, oneshot};

/// Longest wait for the PTZ actor to answer a command.
const COMMAND_TIMEOUT: Duration = Duration::from_secs(3);

pub async fn status(State(hub): State<Hub>) -> Json<Value> {
    let omni = hub.omni.borrow().clone();
    let ptz = hub.ptz.borrow().clone();
    let journal = hub.journal.borrow().clone();
    Json(json!({
        "omni": {
            "frame": omni.frame,
            "t_s": omni.t_s,
            "tracks": omni.tracks.len(),
            "geometry": omni.geometry,
            "health": omni.health,
            "camera": omni.camera,
        },
        "ptz": ptz.as_ref(),
        "counts": journal.counts,
        "classified": journal.records.len(),
    }))
}

pub async fn tracks(State(hub): State<Hub>) -> Json<Value> {
    let omni = hub.omni.borrow().clone();
    Json(json!({ "frame": omni.frame, "t_s": omni.t_s, "tracks": omni.tracks }))
}

pub async fn classifications(State(hub): State<Hub>) -> Json<Value> {
    let j = hub.journal.borrow().clone();
    Json(json!({ "records": j.records, "counts": j.counts }))
}

/// The PTZ's recent scheduling decisions and operator commands, oldest first (the SSE
/// `schedule` / `command` events that came before the client connected).
pub async fn activity(State(hub): State<Hub>) -> Json<Value> {
    let a = hub.activity.borrow().clone();
    Json(json!({ "entries": a.entries }))
}

pub async fn counts(State(hub): State<Hub>) -> Json<Value> {
    let j = hub.journal.borrow().clone();
    Json(json!({ "counts": j.counts, "history": j.history }))
}

/// `{"class": ...}` where the key must be present (`null` = no target).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetBody {
    #[serde(default, deserialize_with = "present")]
    class: Option<Option<ObjectClass>>,
}

fn present<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Option<ObjectClass>>, D::Error> {
    Option::<ObjectClass>::deserialize(d).map(Some)
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnabledBody {
    enabled: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointBody {
    x: f64,
    y: f64,
}

async fn send(hub: &Hub, command: PtzCommand) -> Result<Json<PtzSnapshot>, ApiError> {
    let (reply, rx) = oneshot::channel();
    hub.commands.try_send(PtzRequest { command, reply }).map_err(|e| match e {
        mpsc::error::TrySendError::Full(_) => ApiError::Unavailable("the PTZ command queue is full; try again".into()),
        mpsc::error::TrySendError::Closed(_) => ApiError::Unavailable("the PTZ actor is not running".into()),
    })?;
    match tokio::time::timeout(COMMAND_TIMEOUT, rx).await {
        Ok(Ok(Ok(snapshot))) => Ok(Json(snapshot)),
        Ok(Ok(Err(e))) => Err(match e {
            super::hub::CommandError::Unreachable { .. } => ApiError::Unprocessable(e.to_string()),
            super::hub::CommandError::Driver(_) => ApiError::Unavailable(e.to_string()),
        }),
        Ok(Err(_)) => Err(ApiError::Unavailable("the PTZ actor stopped before answering".into())),
        Err(_) => Err(ApiError::Unavailable(format!("the PTZ actor did not answer within {} s", COMMAND_TIMEOUT.as_secs()))),
    }
}

pub async fn set_target(State(hub): State<Hub>, ApiJson(b): ApiJson<TargetBody>) -> Result<Json<PtzSnapshot>, ApiError> {
    let class = b.class.ok_or_else(|| ApiError::Unprocessable("missing field `class` (use null for no target)".into()))?;
    send(&hub, PtzCommand::SetTarget { class }).await
}

pub async fn set_follow(State(hub): State<Hub>, ApiJson(b): ApiJson<EnabledBody>) -> Result<Json<PtzSnapshot>, ApiError> {
    send(&hub, PtzCommand::SetFollow { enabled: b.enabled }).await
}

pub async fn set_zoom_follow(State(hub): State<Hub>, ApiJson(b): ApiJson<EnabledBody>) -> Result<Json<PtzSnapshot>, ApiError> {
    send(&hub, PtzCommand::SetZoomFollow { enabled: b.enabled }).await
}

pub async fn point(State(hub): State<Hub>, ApiJson(b): ApiJson<PointBody>) -> Result<Json<PtzSnapshot>, ApiError> {
    let geometry = hub.omni.borrow().geometry;
    let (w, h) = geometry.map_or((f64::INFINITY, f64::INFINITY), |g| (g.width as f64, g.height as f64));
    if !(b.x.is_finite() && b.y.is_finite() && b.x >= 0.0 && b.y >= 0.0 && b.x < w && b.y < h) {
        return Err(ApiError::Unprocessable(format!("omni pixel ({}, {}) is outside the {w}x{h} image", b.x, b.y)));
    }
    send(&hub, PtzCommand::Point { x: b.x, y: b.y }).await
}

pub async fn home(State(hub): State<Hub>) -> Result<Json<PtzSnapshot>, ApiError> {
    send(&hub, PtzCommand::Home).await
}

/// One recorded clip: the video and, when present, its sidecar.
#[derive(Debug, Serialize)]
pub struct Recording {
    pub name: String,
    pub bytes: u64,
    /// Seconds since the Unix epoch.
    pub modified_s: u64,
    pub url: String,
    /// The sidecar (track id, class, start/end, frames); `None` when it is missing or unreadable.
    pub meta: Option<ClipMeta>,
}

fn is_video(name: &str) -> bool {
    matches!(content_type(name), "video/mp4" | "video/webm" | "video/x-matroska" | "video/x-msvideo")
}

/// File names the recordings endpoint serves: one plain path component of safe characters, no
/// leading dot. Everything else (separators, `..`, encoded tricks once decoded) is refused before
/// the file system is touched.
pub fn safe_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 200
        && !name.starts_with('.')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'))
}

fn content_type(name: &str) -> &'static str {
    match name.rsplit('.').next().map(|e| e.to_ascii_lowercase()).as_deref() {
        Some("mp4") => "video/mp4",
        Some("webm") => "video/webm",
        Some("mkv") => "video/x-matroska",
        Some("avi") => "video/x-msvideo",
        Some("json") => "application/json",
        Some("jpg") | Some("jpeg") => "image/jpeg",
        Some("png") => "image/png",
        _ => "application/octet-stream",
    }
}

pub async fn recordings(State(hub): State<Hub>) -> Result<Json<Value>, ApiError> {
    let dir = hub.web.recordings.clone();
    let mut out = Vec::new();
    let mut rd = match tokio::fs::read_dir(&dir).await {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Ok(Json(json!({ "dir": dir, "recordings": out })));
        }
        Err(e) => return Err(ApiError::Internal(format!("recordings folder {}: {e}", dir.display()))),
    };
    while let Some(entry) = rd.next_entry().await.map_err(|e| ApiError::Internal(format!("recordings folder {}: {e}", dir.display())))? {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Ok(meta) = entry.metadata().await else { continue };
        if !meta.is_file() || !safe_name(&name) || !is_video(&name) {
            continue;
        }
        let modified_s = meta.modified().ok().and_then(|t| t.duration_since(UNIX_EPOCH).ok()).map_or(0, |d| d.as_secs());
        let sidecar = tokio::fs::read(sidecar_path(&entry.path())).await.ok();
        let clip = sidecar.and_then(|b| serde_json::from_slice::<ClipMeta>(&b).ok());
        out.push(Recording { url: format!("/recordings/{name}"), name, bytes: meta.len(), modified_s, meta: clip });
    }
    out.sort_by(|a, b| b.modified_s.cmp(&a.modified_s).then_with(|| a.name.cmp(&b.name)));
    Ok(Json(json!({ "dir": dir, "recordings": out })))
}

pub async fn recording(State(hub): State<Hub>, Path(name): Path<String>, headers: HeaderMap) -> Result<Response, ApiError> {
    if !safe_name(&name) {
        return Err(ApiError::BadRequest(format!("{name:?} is not a recording name")));
    }
    let dir = hub.web.recordings.clone();
    let path: PathBuf = dir.join(&name);
    // Refuse symlinks pointing out of the folder, too.
    let (Ok(real_dir), Ok(real)) = (tokio::fs::canonicalize(&dir).await, tokio::fs::canonicalize(&path).await) else {
        return Err(ApiError::NotFound(format!("no recording {name:?}")));
    };
    if !real.starts_with(&real_dir) {
        return Err(ApiError::NotFound(format!("no recording {name:?}")));
    }
    let mut file = tokio::fs::File::open(&real).await.map_err(|_| ApiError::NotFound(format!("no recording {name:?}")))?;
    let len = file.metadata().await.map(|m| m.len()).unwrap_or(0);
    // A browser's <video> asks for byte ranges to seek; serve one range, or the whole file.
    let range = headers.get(header::RANGE).and_then(|v| v.to_str().ok()).map(|v| byte_range(v, len));
    let (status, start, end) = match range {
        None => (StatusCode::OK, 0, len),
        Some(Some((a, b))) => (StatusCode::PARTIAL_CONTENT, a, b + 1),
        Some(None) => {
            return Ok((StatusCode::RANGE_NOT_SATISFIABLE, [(header::CONTENT_RANGE, format!("bytes */{len}"))]).into_response());
        }
    };
    file.seek(std::io::SeekFrom::Start(start)).await.map_err(|e| ApiError::Internal(format!("recording {name:?}: {e}")))?;
    let stream = futures_util::stream::unfold((file, end - start), |(mut f, left)| async move {
        if left == 0 {
            return None;
        }
        let mut buf = vec![0u8; (64 * 1024usize).min(left as usize)];
        match f.read(&mut buf).await {
            Ok(0) => None,
            Ok(n) => {
                buf.truncate(n);
                Some((Ok::<Bytes, std::io::Error>(Bytes::from(buf)), (f, left - n as u64)))
            }
            Err(e) => Some((Err(e), (f, 0))),
        }
    });
    let mut resp = (
        status,
        [
            (header::CONTENT_TYPE, content_type(&name).to_string()),
            (header::CONTENT_LENGTH, (end - start).to_string()),
            (header::ACCEPT_RANGES, "bytes".to_string()),
        ],
        Body::from_stream(stream),
    )
        .into_response();
    if status == StatusCode::PARTIAL_CONTENT {
        if let Ok(v) = header::HeaderValue::from_str(&format!("bytes {start}-{}/{len}", end - 1)) {
            resp.headers_mut().insert(header::CONTENT_RANGE, v);
        }
    }
    Ok(resp)
}

/// The inclusive byte range of a `Range: bytes=a-b | a- | -n` header in a file of `len` bytes;
/// `None` when it cannot be satisfied (or asks for several ranges, which we do not serve).
pub fn byte_range(header: &str, len: u64) -> Option<(u64, u64)> {
    let spec = header.trim().strip_prefix("bytes=")?;
    if spec.contains(',') || len == 0 {
        return None;
    }
    let (a, b) = spec.split_once('-')?;
    let (a, b) = (a.trim(), b.trim());
    let (start, end) = if a.is_empty() {
        let n: u64 = b.parse().ok()?;
        (len.saturating_sub(n), len - 1)
    } else {
        let start: u64 = a.parse().ok()?;
        let end = if b.is_empty() { len - 1 } else { b.parse::<u64>().ok()?.min(len - 1) };
        (start, end)
    };
    (start <= end && start < len).then_some((start, end))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn safe_names() {
        assert!(safe_name("follow_0012_car.mp4"));
        for bad in ["", "..", "../x", "a/b", ".hidden", "a\\b", "x%2F..", "é.mp4"] {
            assert!(!safe_name(bad), "{bad}");
        }
    }

    #[test]
    fn byte_ranges() {
        assert_eq!(byte_range("bytes=0-99", 1000), Some((0, 99)));
        assert_eq!(byte_range("bytes=500-", 1000), Some((500, 999)));
        assert_eq!(byte_range("bytes=-100", 1000), Some((900, 999)));
        assert_eq!(byte_range("bytes=900-5000", 1000), Some((900, 999)));
        for bad in ["bytes=1000-", "bytes=5-2", "bytes=0-1,5-6", "items=0-1", "bytes=x-1", "bytes=0-1"] {
            let len = if bad == "bytes=0-1" { 0 } else { 1000 };
            assert_eq!(byte_range(bad, len), None, "{bad}");
        }
    }
}
