//! The HTTP/1.1 POST that carries SOAP to a camera: one connection per request (`Connection:
//! close`, so a camera that dropped a connection never poisons the next call), plain TCP (ONVIF
//! devices on a site network speak `http://`), and one deadline over connect, send and receive.
//! Bodies may come with `Content-Length`, chunked, or delimited by the connection closing.

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};
use thiserror::Error;

/// Why a request got no usable HTTP answer.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum HttpError {
    #[error("bad URL {url:?}: {problem}")]
    BadUrl { url: String, problem: &'static str },
    #[error("{addr}: no answer within {after_s:.2} s")]
    Timeout { addr: String, after_s: f64 },
    #[error("{addr}: {detail}")]
    Io { addr: String, detail: String },
    #[error("{addr}: malformed HTTP response: {problem}")]
    Malformed { addr: String, problem: &'static str },
}

/// A parsed `http://host[:port]/path` URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HttpUrl {
    pub host: String,
    pub port: u16,
    pub path: String,
}

impl HttpUrl {
    pub fn parse(url: &str) -> Result<Self, HttpError> {
        let bad = |problem| HttpError::BadUrl { url: url.to_string(), problem };
        let rest = match url.split_once("://") {
            Some((scheme, rest)) if scheme.eq_ignore_ascii_case("http") => rest,
            Some((scheme, _)) if scheme.eq_ignore_ascii_case("https") => {
                return Err(bad("https is not supported (use the camera's http:// address)"))
            }
            _ => return Err(bad("expected http://host[:port]/path")),
        };
        let (authority, path) = match rest.find('/') {
            Some(i) => (&rest[..i], &rest[i..]),
            None => (rest, "/"),
        };
        if authority.contains('@') {
            return Err(bad("credentials in the URL are not accepted (use --user / --password-env)"));
        }
        let (host, port) = if let Some(v6) = authority.strip_prefix('[') {
            let (h, after) = v6.split_once(']').ok_or_else(|| bad("unterminated [IPv6] host"))?;
            (h, after.strip_prefix(':'))
        } else {
            match authority.rsplit_once(':') {
                Some((h, p)) => (h, Some(p)),
                None => (authority, None),
            }
        };
        if host.is_empty() {
            return Err(bad("no host"));
        }
        let port = match port {
            Some(p) => p.parse().map_err(|_| bad("port is not a number in 1..65535"))?,
            None => 80,
        };
        Ok(Self { host: host.to_string(), port, path: path.to_string() })
    }

    /// `host:port` as written in the `Host` header and error messages.
    pub fn authority(&self) -> String {
        if self.host.contains(':') {
            format!("[{}]:{}", self.host, self.port)
        } else {
            format!("{}:{}", self.host, self.port)
        }
    }
}

impl std::fmt::Display for HttpUrl {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "http://{}{}", self.authority(), self.path)
    }
}

/// A response: status code and body (headers are not needed by SOAP callers).
#[derive(Debug, Clone, PartialEq)]
pub struct HttpResponse {
    pub status: u16,
    pub body: String,
}

/// Largest response accepted; ONVIF answers are a few kB, a runaway peer must not eat memory.
const MAX_RESPONSE_BYTES: usize = 4 << 20;

/// POSTs `body` to `url` with the given extra headers, all within `timeout`.
pub fn post(url: &HttpUrl, headers: &[(&str, String)], body: &str, timeout: Duration) -> Result<HttpResponse, HttpError> {
    let addr = url.authority();
    let deadline = Instant::now() + timeout;
    let timed_out = || HttpError::Timeout { addr: addr.clone(), after_s: timeout.as_secs_f64() };
    let io = |e: std::io::Error| {
        if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) {
            HttpError::Timeout { addr: addr.clone(), after_s: timeout.as_secs_f64() }
        } else {
            HttpError::Io { addr: addr.clone(), detail: e.to_string() }
        }
    };
    let remaining = || deadline.checked_duration_since(Instant::now()).filter(|d| !d.is_zero());

    let addrs: Vec<SocketAddr> = (url.host.as_str(), url.port).to_socket_addrs().map_err(io)?.collect();
    let mut stream = None;
    let mut last_err = None;
    for a in addrs {
        let Some(left) = remaining() else { return Err(timed_out()) };
        match TcpStream::connect_timeout(&a, left) {
            Ok(s) => {
                stream = Some(s);
                break;
            }
            Err(e) => last_err = Some(e),
        }
    }
    let mut stream = match (stream, last_err) {
        (Some(s), _) => s,
        (None, Some(e)) => return Err(io(e)),
        (None, None) => return Err(HttpError::Io { addr, detail: "host name resolves to no address".into() }),
    };
    let _ = stream.set_nodelay(true);

    let mut req = format!(
        "POST {} HTTP/1.1\r\nHost: {}\r\nContent-Length: {}\r\nConnection: close\r\nUser-Agent: hybridcam\r\n",
        url.path,
        url.authority(),
        body.len()
    );
    for (k, v) in headers {
        req.push_str(&format!("{k}: {v}\r\n"));
    }
    req.push_str("\r\n");
    req.push_str(body);
    stream.set_write_timeout(Some(remaining().ok_or_else(timed_out)?)).map_err(io)?;
    stream.write_all(req.as_bytes()).map_err(io)?;

    let mut raw = Vec::new();
    let mut buf = [0u8; 8192];
    let mut head_end = None;
    loop {
        if let Some(end) = head_end {
            if let Some(done) = complete(&raw, end).map_err(|problem| HttpError::Malformed { addr: addr.clone(), problem })? {
                return Ok(done);
            }
        }
        let left = remaining().ok_or_else(timed_out)?;
        stream.set_read_timeout(Some(left)).map_err(io)?;
        let n = match stream.read(&mut buf) {
            Ok(n) => n,
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(e) => return Err(io(e)),
        };
        if n == 0 {
            // Peer closed: fine if the body is delimited by the close, an error otherwise.
            let Some(end) = head_end else {
                return Err(HttpError::Io { addr, detail: "connection closed before a complete response header".into() });
            };
            return match body_at_close(&raw, end) {
                Ok(r) => Ok(r),
                Err(problem) => Err(HttpError::Io { addr, detail: format!("connection closed mid-response ({problem})") }),
            };
        }
        raw.extend_from_slice(&buf[..n]);
        if raw.len() > MAX_RESPONSE_BYTES {
            return Err(HttpError::Malformed { addr, problem: "response larger than 4 MiB" });
        }
        if head_end.is_none() {
            head_end = raw.windows(4).position(|w| w == b"\r\n\r\n").map(|i| i + 4);
        }
    }
}

struct Head {
    status: u16,
    content_length: Option<usize>,
    chunked: bool,
}

fn head(raw: &[u8], end: usize) -> Result<Head, &'static str> {
    let text = std::str::from_utf8(&raw[..end]).map_err(|_| "header is not UTF-8")?;
    let mut lines = text.split("\r\n");
    let status_line = lines.next().ok_or("no status line")?;
    let mut parts = status_line.splitn(3, ' ');
    if !parts.next().is_some_and(|v| v.starts_with("HTTP/1.")) {
        return Err("not an HTTP/1.x status line");
    }
    let status = parts.next().and_then(|s| s.parse().ok()).ok_or("bad status code")?;
    let mut h = Head { status, content_length: None, chunked: false };
    for line in lines {
        if let Some((k, v)) = line.split_once(':') {
            let v = v.trim();
            if k.eq_ignore_ascii_case("content-length") {
                h.content_length = Some(v.parse().map_err(|_| "bad Content-Length")?);
            } else if k.eq_ignore_ascii_case("transfer-encoding") && v.to_ascii_lowercase().contains("chunked") {
                h.chunked = true;
            }
        }
    }
    Ok(h)
}

fn text(bytes: &[u8]) -> Result<String, &'static str> {
    String::from_utf8(bytes.to_vec()).map_err(|_| "body is not UTF-8")
}

/// The response if everything has arrived, None if more is to come.
fn complete(raw: &[u8], end: usize) -> Result<Option<HttpResponse>, &'static str> {
    let h = head(raw, end)?;
    let body = &raw[end..];
    if h.chunked {
        return Ok(dechunk(body)?.map(|b| text(&b)).transpose()?.map(|body| HttpResponse { status: h.status, body }));
    }
    match h.content_length {
        Some(n) if body.len() >= n => Ok(Some(HttpResponse { status: h.status, body: text(&body[..n])? })),
        _ => Ok(None),
    }
}

fn body_at_close(raw: &[u8], end: usize) -> Result<HttpResponse, &'static str> {
    let h = head(raw, end)?;
    if h.chunked || h.content_length.is_some() {
        return Err("body shorter than announced");
    }
    Ok(HttpResponse { status: h.status, body: text(&raw[end..])? })
}

/// Decodes a chunked body; None while the terminating chunk has not arrived.
fn dechunk(mut data: &[u8]) -> Result<Option<Vec<u8>>, &'static str> {
    let mut out = Vec::new();
    loop {
        let Some(eol) = data.windows(2).position(|w| w == b"\r\n") else { return Ok(None) };
        let size_line = std::str::from_utf8(&data[..eol]).map_err(|_| "bad chunk size")?;
        let size_hex = size_line.split(';').next().unwrap_or("").trim();
        let size = usize::from_str_radix(size_hex, 16).map_err(|_| "bad chunk size")?;
        let start = eol + 2;
        if size == 0 {
            return Ok(Some(out));
        }
        if data.len() < start + size + 2 {
            return Ok(None);
        }
        out.extend_from_slice(&data[start..start + size]);
        data = &data[start + size + 2..];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_urls_and_refuses_what_it_cannot_speak() {
        let u = HttpUrl::parse("http://10.0.0.5:8080/onvif/device_service").unwrap();
        assert_eq!((u.host.as_str(), u.port, u.path.as_str()), ("10.0.0.5", 8080, "/onvif/device_service"));
        let u = HttpUrl::parse("HTTP://cam.local").unwrap();
        assert_eq!((u.port, u.path.as_str()), (80, "/"));
        let u = HttpUrl::parse("http://[::1]:81/x").unwrap();
        assert_eq!((u.host.as_str(), u.authority()), ("::1", "[::1]:81".to_string()));
        assert!(matches!(HttpUrl::parse("https://cam/"), Err(HttpError::BadUrl { problem, .. }) if problem.contains("https")));
        assert!(HttpUrl::parse("http://u:p@cam/").is_err());
        assert!(HttpUrl::parse("cam:80").is_err());
        assert!(HttpUrl::parse("http://cam:99999/").is_err());
    }

    #[test]
    fn bodies_by_length_chunks_and_close() {
        let raw = b"HTTP/1.1 200 OK\r\nContent-Length: 5\r\n\r\nhello";
        let end = raw.windows(4).position(|w| w == b"\r\n\r\n").unwrap() + 4;
        assert_eq!(complete(raw, end).unwrap().unwrap().body, "hello");
        assert_eq!(complete(&raw[..raw.len() - 1], end).unwrap(), None);
        assert!(body_at_close(&raw[..raw.len() - 1], end).is_err());

        let raw = b"HTTP/1.1 500 Oops\r\nTransfer-Encoding: chunked\r\n\r\n3\r\nabc\r\n2;x=y\r\nde\r\n0\r\n\r\n";
        let end = raw.windows(4).position(|w| w == b"\r\n\r\n").unwrap() + 4;
        let r = complete(raw, end).unwrap().unwrap();
        assert_eq!((r.status, r.body.as_str()), (500, "abcde"));
        assert_eq!(complete(&raw[..raw.len() - 6], end).unwrap(), None);

        let raw = b"HTTP/1.0 200 OK\r\nServer: x\r\n\r\n<a/>";
        let end = raw.windows(4).position(|w| w == b"\r\n\r\n").unwrap() + 4;
        assert_eq!(body_at_close(raw, end).unwrap().body, "<a/>");
        assert!(head(b"SSH-2.0\r\n\r\n", 11).is_err());
    }
}
