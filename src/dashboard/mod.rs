//! The operators' dashboard and HTTP API (axum): router, JSON API, MJPEG streams, SSE events,
//! Prometheus metrics, the embedded web page, token check. Readers only: everything it shows
//! comes from the [`hub::Hub`] the camera loops publish into.

pub mod api;
pub mod assets;
pub mod auth;
pub mod error;
pub mod events;
pub mod hub;
pub mod metrics;
pub mod streams;

use axum::extract::{DefaultBodyLimit, State};
use axum::http::header;
use axum::response::IntoResponse;
use axum::routing::{get, post};
use axum::Router;
use error::ApiError;
use hub::{Camera, Hub};

/// The whole HTTP surface on a hub.
pub fn router(hub: Hub) -> Router {
    let limit = hub.web.max_body_bytes;
    Router::new()
        .route("/", get(assets::index))
        .route("/index.html", get(assets::index))
        .route("/app.js", get(assets::app_js))
        .route("/style.css", get(assets::style))
        .route("/api/status", get(api::status))
        .route("/api/tracks", get(api::tracks))
        .route("/api/classifications", get(api::classifications))
        .route("/api/activity", get(api::activity))
        .route("/api/counts", get(api::counts))
        .route("/api/events", get(|State(h): State<Hub>| async move { events::sse(&h) }))
        .route("/api/target", post(api::set_target))
        .route("/api/follow", post(api::set_follow))
        .route("/api/zoom_follow", post(api::set_zoom_follow))
        .route("/api/ptz/point", post(api::point))
        .route("/api/ptz/home", post(api::home))
        .route("/api/recordings", get(api::recordings))
        .route("/recordings/{name}", get(api::recording))
        .route("/stream/omni.mjpg", get(|State(h): State<Hub>| async move { streams::mjpeg(&h, Camera::Omni) }))
        .route("/stream/ptz.mjpg", get(|State(h): State<Hub>| async move { streams::mjpeg(&h, Camera::Ptz) }))
        .route(
            "/metrics",
            get(|State(h): State<Hub>| async move {
                ([(header::CONTENT_TYPE, "text/plain; version=0.0.4; charset=utf-8")], metrics::render(&h)).into_response()
            }),
        )
        .fallback(|uri: axum::http::Uri| async move { ApiError::NotFound(format!("no route for {}", uri.path())) })
        .method_not_allowed_fallback(|| async { ApiError::Other(axum::http::StatusCode::METHOD_NOT_ALLOWED, "method not allowed".into()) })
        .layer(DefaultBodyLimit::max(limit))
        .layer(axum::middleware::from_fn_with_state(hub.clone(), auth::guard))
        .with_state(hub)
}
