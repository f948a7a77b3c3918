//! `GET /api/events`: Server-Sent Events, one JSON object per `data:` line, with a `type` field:
//! `omni` (the omni snapshot, every frame), `ptz` (the PTZ snapshot), entries
//! from the event broadcast (`omni`, `classification`, `schedule`, `command`, see
//! [`super::hub::HubEvent`]) and `lagged` when this client fell behind and missed events.
//! Snapshots come from `watch`es, so a slow client skips snapshots rather than queueing them.

use super::hub::{Hub, HubEvent, Metrics, OmniSnapshot, PtzSnapshot};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::IntoResponse;
use serde::Serialize;
use serde_json::json;
use std::convert::Infallible;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{broadcast, watch};

#[derive(Serialize)]
struct Tagged<'a, T: Serialize> {
    #[serde(rename = "type")]
    kind: &'static str,
    #[serde(flatten)]
    body: &'a T,
}

fn event<T: Serialize>(kind: &'static str, body: &T) -> Event {
    let text = serde_json::to_string(&Tagged { kind, body }).unwrap_or_else(|e| json!({"type": "error", "error": e.to_string()}).to_string());
    Event::default().data(text)
}

struct ClientGuard(Arc<Metrics>);
impl Drop for ClientGuard {
    fn drop(&mut self) {
        self.0.sse_clients.fetch_sub(1, Ordering::Relaxed);
    }
}

struct Client {
    omni: watch::Receiver<Arc<OmniSnapshot>>,
    ptz: watch::Receiver<Arc<PtzSnapshot>>,
    events: broadcast::Receiver<HubEvent>,
    first: bool,
    omni_open: bool,
    ptz_open: bool,
    _guard: ClientGuard,
}

pub fn sse(hub: &Hub) -> impl IntoResponse {
    hub.metrics.sse_clients.fetch_add(1, Ordering::Relaxed);
    let client = Client {
        omni: hub.omni.clone(),
        ptz: hub.ptz.clone(),
        events: hub.subscribe(),
        first: true,
        omni_open: true,
        ptz_open: true,
        _guard: ClientGuard(Arc::clone(&hub.metrics)),
    };
    let stream = futures_util::stream::unfold(client, |mut c| async move {
        if c.first {
            // The current PTZ state at once, so a new page does not wait for the next change.
            c.first = false;
            let p = c.ptz.borrow_and_update().clone();
            return Some((Ok::<Event, Infallible>(event("ptz", p.as_ref())), c));
        }
        loop {
            if !c.omni_open && !c.ptz_open {
                return None;
            }
            tokio::select! {
                biased;
                r = c.events.recv() => match r {
                    Ok(e) => return Some((Ok(Event::default().data(serde_json::to_string(&e).unwrap_or_default())), c)),
                    Err(broadcast::error::RecvError::Lagged(n)) => {
                        return Some((Ok(Event::default().data(json!({"type": "lagged", "missed": n}).to_string())), c))
                    }
                    Err(broadcast::error::RecvError::Closed) => return None,
                },
                r = c.ptz.changed(), if c.ptz_open => match r {
                    Ok(()) => {
                        let p = c.ptz.borrow_and_update().clone();
                        return Some((Ok(event("ptz", p.as_ref())), c));
                    }
                    Err(_) => c.ptz_open = false,
                },
                r = c.omni.changed(), if c.omni_open => match r {
                    Ok(()) => {
                        let o = c.omni.borrow_and_update().clone();
                        return Some((Ok(event("omni", o.as_ref())), c));
                    }
                    Err(_) => c.omni_open = false,
                },
            }
        }
    });
    Sse::new(stream).keep_alive(KeepAlive::new().interval(Duration::from_secs(15)))
}
