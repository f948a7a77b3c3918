//! Access token check and request accounting, as one middleware in front of every route.
//!
//! With a token configured every endpoint — the page, its scripts, the streams — requires it, as
//! `Authorization: Bearer <token>` or `?token=<token>` (browsers cannot set headers on `<img>` or
//! `EventSource`, so the page passes it on in the query).

use super::error::ApiError;
use super::hub::Hub;
use axum::extract::{Request, State};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use std::sync::atomic::Ordering;

/// Compares in time independent of where the strings differ.
fn same(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// The token a request carries, if any.
fn presented(req: &Request) -> Option<String> {
    if let Some(v) = req.headers().get("authorization").and_then(|v| v.to_str().ok()) {
        if let Some(t) = v.strip_prefix("Bearer ") {
            return Some(t.trim().to_string());
        }
    }
    let q = req.uri().query()?;
    form_token(q)
}

fn form_token(query: &str) -> Option<String> {
    query.split('&').find_map(|kv| {
        let (k, v) = kv.split_once('=')?;
        (k == "token").then(|| percent_decode(v))
    })
}

/// Minimal %XX decoding (tokens are plain ASCII; a malformed escape is kept literally).
fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            if let Some(v) = std::str::from_utf8(&b[i + 1..i + 3]).ok().and_then(|h| u8::from_str_radix(h, 16).ok()) {
                out.push(v);
                i += 3;
                continue;
            }
        }
        out.push(if b[i] == b'+' { b' ' } else { b[i] });
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

pub async fn guard(State(hub): State<Hub>, req: Request, next: Next) -> Response {
    let m = &hub.metrics;
    m.http_requests.fetch_add(1, Ordering::Relaxed);
    let resp = match &hub.web.token {
        Some(token) if !presented(&req).is_some_and(|t| same(&t, token)) => ApiError::Unauthorized.into_response(),
        _ => next.run(req).await,
    };
    let s = resp.status();
    if s.is_client_error() {
        m.http_client_errors.fetch_add(1, Ordering::Relaxed);
    } else if s.is_server_error() {
        m.http_server_errors.fetch_add(1, Ordering::Relaxed);
    }
    resp
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn token_from_query_and_comparison() {
        assert_eq!(form_token("a=1&token=abc%2Fdef").as_deref(), Some("abc/def"));
        assert_eq!(form_token("tokens=x"), None);
        assert!(same("abc", "abc") && !same("abc", "abd") && !same("abc", "ab"));
        assert_eq!(percent_decode("%4"), "%4");
        assert_eq!(percent_decode("%é"), "%é");
    }
}
