//! SOAP 1.2 over HTTP: wraps an operation body in an envelope (with the WS-Security header when
//! there are credentials), posts it, and returns the answer's first body element or the fault.
//!
//! A fault is recognised by its content, not only by the HTTP status: some devices (ipycam
//! among them) answer faults with 200 OK.

use std::time::{Duration, SystemTime};
use thiserror::Error;

use super::http::{self, HttpError, HttpUrl};
use super::wsse::{utc_timestamp, Credentials};
use super::xml::{self, Element, XmlError};

pub const SOAP_ENV_NS: &str = "http://www.w3.org/2003/05/soap-envelope";

/// Why a SOAP call failed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SoapError {
    #[error(transparent)]
    Http(#[from] HttpError),
    /// The device answered with a SOAP fault (`code` is the most specific subcode, e.g.
    /// `ter:InvalidPosition`).
    #[error("SOAP fault {code}: {reason}")]
    Fault { code: String, reason: String, http_status: u16 },
    #[error("HTTP {status} without a SOAP answer from {url}")]
    Status { url: String, status: u16 },
    #[error("unreadable answer from {url}: {source}")]
    Xml { url: String, source: XmlError },
    #[error("answer from {url} has no {what}")]
    Shape { url: String, what: &'static str },
}

impl SoapError {
    /// True for failures a retry may fix: no answer or a broken connection.
    pub fn is_transient(&self) -> bool {
        matches!(self, SoapError::Http(HttpError::Timeout { .. } | HttpError::Io { .. }))
    }
}

/// Posts SOAP requests for one camera. `Debug` never shows the password.
#[derive(Debug, Clone)]
pub struct SoapClient {
    credentials: Option<Credentials>,
    timeout: Duration,
    /// Camera clock minus ours, seconds: the `Created` time must be in the camera's clock, or it
    /// rejects the token as stale.
    clock_offset_s: f64,
}

impl SoapClient {
    pub fn new(credentials: Option<Credentials>, timeout: Duration) -> Self {
        Self { credentials, timeout, clock_offset_s: 0.0 }
    }

    pub fn set_clock_offset(&mut self, offset_s: f64) {
        self.clock_offset_s = offset_s;
    }

    pub fn timeout(&self) -> Duration {
        self.timeout
    }

    /// The full envelope for `body` (an operation element with its own xmlns declarations).
    pub fn envelope(&self, body: &str, authenticated: bool) -> String {
        let header = match (&self.credentials, authenticated) {
            (Some(c), true) => {
                let nonce: [u8; 16] = rand::random();
                let now = SystemTime::now();
                let created = if self.clock_offset_s >= 0.0 {
                    now + Duration::from_secs_f64(self.clock_offset_s)
                } else {
                    now.checked_sub(Duration::from_secs_f64(-self.clock_offset_s)).unwrap_or(now)
                };
                format!("<s:Header>{}</s:Header>", c.security_header(&nonce, &utc_timestamp(created)))
            }
            _ => String::new(),
        };
        format!("<?xml version=\"1.0\" encoding=\"UTF-8\"?><s:Envelope xmlns:s=\"{SOAP_ENV_NS}\">{header}<s:Body>{body}</s:Body></s:Envelope>")
    }

    /// Calls `action` (the operation's full action URI) at `url` and returns the answer's first
    /// body element. `authenticated: false` is for the few calls the spec allows anonymously
    /// (GetSystemDateAndTime), which some devices refuse when a token *is* sent.
    pub fn call(&self, url: &HttpUrl, action: &str, body: &str, authenticated: bool) -> Result<Element, SoapError> {
        let envelope = self.envelope(body, authenticated);
        let headers = [
            ("Content-Type", format!("application/soap+xml; charset=utf-8; action=\"{action}\"")),
            ("SOAPAction", format!("\"{action}\"")),
        ];
        let resp = http::post(url, &headers, &envelope, self.timeout)?;
        parse_answer(&url.to_string(), resp.status, &resp.body)
    }
}

/// The first element of the SOAP body, or the fault it carries.
pub fn parse_answer(url: &str, status: u16, body: &str) -> Result<Element, SoapError> {
    let root = match xml::parse(body) {
        Ok(r) => r,
        Err(_) if status >= 300 || body.trim().is_empty() => return Err(SoapError::Status { url: url.into(), status }),
        Err(source) => return Err(SoapError::Xml { url: url.into(), source }),
    };
    let Some(body_el) = root.child("Body").filter(|_| root.name == "Envelope") else {
        if status >= 300 {
            return Err(SoapError::Status { url: url.into(), status });
        }
        return Err(SoapError::Shape { url: url.into(), what: "SOAP Envelope/Body" });
    };
    match body_el.children.first() {
        Some(f) if f.name == "Fault" => Err(fault(f, status)),
        Some(first) if status < 300 => Ok(first.clone()),
        Some(_) => Err(SoapError::Status { url: url.into(), status }),
        None if status >= 300 => Err(SoapError::Status { url: url.into(), status }),
        // An empty body is a valid answer to some operations; give callers an empty element.
        None => Ok(Element::default()),
    }
}

/// Reads a SOAP 1.2 (Code/Subcode…/Value, Reason/Text) or 1.1 (faultcode, faultstring) fault.
fn fault(f: &Element, http_status: u16) -> SoapError {
    let mut code = String::new();
    let mut c = f.child("Code");
    while let Some(el) = c {
        if let Some(v) = el.child("Value") {
            code = v.trimmed().to_string();
        }
        c = el.child("Subcode");
    }
    if code.is_empty() {
        code = f.child("faultcode").map(|e| e.trimmed().to_string()).unwrap_or_else(|| "unknown".into());
    }
    let reason = f
        .path(&["Reason", "Text"])
        .or_else(|| f.child("faultstring"))
        .map(|e| e.trimmed().to_string())
        .filter(|r| !r.is_empty())
        .unwrap_or_else(|| "no reason given".into());
    SoapError::Fault { code, reason, http_status }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_are_read_by_content_in_both_soap_versions() {
        let soap12 = r#"<env:Envelope xmlns:env="http://www.w3.org/2003/05/soap-envelope" xmlns:ter="http://www.onvif.org/ver10/error">
<env:Body><env:Fault><env:Code><env:Value>env:Sender</env:Value><env:Subcode><env:Value>ter:InvalidArgVal</env:Value>
<env:Subcode><env:Value>ter:InvalidPosition</env:Value></env:Subcode></env:Subcode></env:Code>
<env:Reason><env:Text xml:lang="en">Position out of bounds</env:Text></env:Reason></env:Fault></env:Body></env:Envelope>"#;
        assert_eq!(
            parse_answer("u", 400, soap12),
            Err(SoapError::Fault { code: "ter:InvalidPosition".into(), reason: "Position out of bounds".into(), http_status: 400 })
        );
        // 200 OK carrying a fault is still a fault.
        assert!(matches!(parse_answer("u", 200, soap12), Err(SoapError::Fault { http_status: 200, .. })));
        let soap11 = "<s:Envelope xmlns:s='x'><s:Body><s:Fault><faultcode>s:Client</faultcode><faultstring>busy</faultstring></s:Fault></s:Body></s:Envelope>";
        assert_eq!(
            parse_answer("u", 500, soap11),
            Err(SoapError::Fault { code: "s:Client".into(), reason: "busy".into(), http_status: 500 })
        );
    }

    #[test]
    fn answers_statuses_and_garbage() {
        let ok = "<s:Envelope><s:Body><tptz:StopResponse/></s:Body></s:Envelope>";
        assert_eq!(parse_answer("u", 200, ok).unwrap().name, "StopResponse");
        assert_eq!(parse_answer("u", 401, "<html>nope</html>"), Err(SoapError::Status { url: "u".into(), status: 401 }));
        assert_eq!(parse_answer("u", 500, ok), Err(SoapError::Status { url: "u".into(), status: 500 }));
        assert!(matches!(parse_answer("u", 200, "<s:Envelope><s:Body>"), Err(SoapError::Xml { .. })));
        assert!(matches!(parse_answer("u", 200, "<html/>"), Err(SoapError::Shape { .. })));
    }

    #[test]
    fn envelope_carries_the_token_only_when_asked() {
        let c = SoapClient::new(Some(Credentials::new("admin", "pw")), Duration::from_secs(1));
        let e = c.envelope("<x/>", true);
        let root = xml::parse(&e).unwrap();
        let tok = root.path(&["Header", "Security", "UsernameToken"]).unwrap();
        assert_eq!(tok.child("Username").unwrap().text, "admin");
        assert_eq!(tok.child("Nonce").unwrap().text.len(), 24);
        assert!(tok.child("Created").unwrap().text.ends_with('Z'));
        assert_eq!(root.path(&["Body", "x"]).map(|x| x.name.as_str()), Some("x"));
        assert!(!c.envelope("<x/>", false).contains("Security"));
        // Two envelopes never reuse a nonce.
        assert_ne!(xml::parse(&c.envelope("<x/>", true)).unwrap().find("Nonce"), root.find("Nonce"));
    }
}
