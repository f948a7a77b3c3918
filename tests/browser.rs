//! End to end in a real headless browser: `hybridcam serve` on a free port, Debian's chromium
//! driven over WebDriver (chromedriver) with a tiny HTTP/1.1 client (no extra crates). The page
//! must show both live views changing, fill the track table, log a classification, and follow a
//! target-class change in the PTZ panel. Waiting here is polling for a condition of external
//! processes (real time by nature), each with a deadline.
//!
//! Skipped, with a message, when chromium or chromedriver is missing and HYBRIDCAM_BROWSER_TESTS=0;
//! missing browsers fail otherwise (scripts/install-deps.sh installs them).
//! HYBRIDCAM_SCREENSHOT_DIR=dir saves dashboard screenshots there (used for docs/img/).

use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const CHROMIUM: &str = "/usr/bin/chromium";
const CHROMEDRIVER: &str = "/usr/bin/chromedriver";
const ELEMENT: &str = "element-6066-11e4-a52e-4f735466cecf";

/// Kills a child we started when the test ends, however it ends.
struct Proc(Child);
impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// One HTTP/1.1 request with `Connection: close`; returns status and body.
fn http(port: u16, method: &str, path: &str, body: Option<&Value>) -> Result<(u16, String), String> {
    let mut s = TcpStream::connect(("127.0.0.1", port)).map_err(|e| e.to_string())?;
    s.set_read_timeout(Some(Duration::from_secs(60))).map_err(|e| e.to_string())?;
    let payload = body.map(|b| b.to_string()).unwrap_or_default();
    let req = format!(
        "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{payload}",
        payload.len()
    );
    s.write_all(req.as_bytes()).map_err(|e| e.to_string())?;
    // Servers may keep the connection open despite `Connection: close`: read what the headers say.
    let mut r = BufReader::new(s);
    let mut head = String::new();
    loop {
        let mut line = String::new();
        if r.read_line(&mut line).map_err(|e| e.to_string())? == 0 || line == "\r\n" {
            break;
        }
        head.push_str(&line);
    }
    let status = head.split(' ').nth(1).and_then(|c| c.parse().ok()).ok_or("no status")?;
    let lower = head.to_ascii_lowercase();
    let length = lower.lines().find_map(|l| l.strip_prefix("content-length:").and_then(|v| v.trim().parse::<usize>().ok()));
    let mut raw = Vec::new();
    if let Some(n) = length {
        raw.resize(n, 0);
        r.read_exact(&mut raw).map_err(|e| e.to_string())?;
    } else {
        r.read_to_end(&mut raw).map_err(|e| e.to_string())?;
    }
    let text = String::from_utf8_lossy(&raw).into_owned();
    let body = if lower.contains("transfer-encoding: chunked") { dechunk(&text) } else { text };
    Ok((status, body))
}

fn dechunk(mut s: &str) -> String {
    let mut out = String::new();
    while let Some((size, rest)) = s.split_once("\r\n") {
        let Ok(n) = usize::from_str_radix(size.trim(), 16) else { break };
        if n == 0 || rest.len() < n {
            break;
        }
        out.push_str(&rest[..n]);
        s = rest[n..].trim_start_matches("\r\n");
    }
    out
}

struct WebDriver {
    port: u16,
    session: String,
}

/// Ends the session however the test ends: chromedriver then quits its Chromium, which killing
/// chromedriver alone (the `Proc` guard) would leave running.
impl Drop for WebDriver {
    fn drop(&mut self) {
        let _ = http(self.port, "DELETE", &format!("/session/{}", self.session), None);
    }
}

impl WebDriver {
    fn call(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        let (status, text) = http(self.port, method, &format!("/session/{}{path}", self.session), body.as_ref())
            .unwrap_or_else(|e| panic!("WebDriver {path}: {e}"));
        let v: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("WebDriver {path}: {e}: {text}"));
        assert_eq!(status, 200, "WebDriver {path}: {v}");
        v["value"].clone()
    }
    fn script(&self, js: &str) -> Value {
        self.call("POST", "/execute/sync", Some(json!({"script": js, "args": []})))
    }
    fn element(&self, css: &str) -> String {
        let v = self.call("POST", "/element", Some(json!({"using": "css selector", "value": css})));
        v[ELEMENT].as_str().unwrap_or_else(|| panic!("no element {css}: {v}")).to_string()
    }
    fn element_png(&self, css: &str) -> String {
        let id = self.element(css);
        self.call("GET", &format!("/element/{id}/screenshot"), None).as_str().unwrap().to_string()
    }
}

/// Polls `f` until it returns Some, or fails after `secs`.
fn wait_for<T>(what: &str, secs: u64, mut f: impl FnMut() -> Option<T>) -> T {
    let deadline = Instant::now() + Duration::from_secs(secs);
    loop {
        if let Some(v) = f() {
            return v;
        }
        assert!(Instant::now() < deadline, "timed out after {secs} s waiting for {what}");
        std::thread::sleep(Duration::from_millis(250));
    }
}

fn save_png(name: &str, b64: &str) {
    let Some(dir) = std::env::var_os("HYBRIDCAM_SCREENSHOT_DIR") else { return };
    let bytes = decode_base64(b64);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(Path::new(&dir).join(name), bytes).unwrap();
}

fn decode_base64(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => Some(c - b'A'),
        b'a'..=b'z' => Some(c - b'a' + 26),
        b'0'..=b'9' => Some(c - b'0' + 52),
        b'+' => Some(62),
        b'/' => Some(63),
        _ => None,
    };
    let digits: Vec<u8> = s.bytes().filter_map(val).collect();
    digits.chunks(4).flat_map(|c| {
        let n = c.iter().enumerate().fold(0u32, |acc, (i, &d)| acc | (d as u32) << (18 - 6 * i));
        let bytes = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
        bytes.into_iter().take(c.len().saturating_sub(1)).collect::<Vec<_>>()
    }).collect()
}

#[test]
fn dashboard_in_headless_chromium() {
    if !(Path::new(CHROMIUM).exists() && Path::new(CHROMEDRIVER).exists()) {
        if std::env::var("HYBRIDCAM_BROWSER_TESTS").as_deref() == Ok("0") {
            println!("SKIPPED dashboard_in_headless_chromium: {CHROMIUM} or {CHROMEDRIVER} missing (HYBRIDCAM_BROWSER_TESTS=0)");
            return;
        }
        panic!("{CHROMIUM} / {CHROMEDRIVER} missing: run scripts/install-deps.sh, or set HYBRIDCAM_BROWSER_TESTS=0 to skip");
    }
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("serve.toml");
    let recordings = dir.path().join("recordings");
    std::fs::write(&config, format!("[site]\nrecordings = {recordings:?}\n")).unwrap();
    // A clip written by our recorder, to play in the page: the browser must decode what we write.
    write_test_clip(&recordings);
    let mut serve = Proc(
        Command::new(env!("CARGO_BIN_EXE_hybridcam"))
            .args(["serve", "--bind", "127.0.0.1:0", "--config"])
            .arg(&config)
            .env("HYBRIDCAM_LOG", "info")
            .env_remove("HYBRIDCAM_TOKEN")
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    // The log says where the dashboard is.
    let stderr = serve.0.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let mut log = Vec::new();
    let base = wait_for("the dashboard URL in the log", 60, || {
        let line = rx.try_recv().ok()?;
        log.push(line.clone());
        line.split("dashboard at ").nth(1).map(|u| u.trim().to_string())
    });
    let port: u16 = base.trim_end_matches('/').rsplit(':').next().unwrap().parse().unwrap();

    let wd_port = free_port();
    let profile = tempfile::tempdir().unwrap();
    let _driver = Proc(Command::new(CHROMEDRIVER).arg(format!("--port={wd_port}")).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap());
    wait_for("chromedriver", 30, || http(wd_port, "GET", "/status", None).ok().filter(|(s, _)| *s == 200));
    let caps = json!({"capabilities": {"alwaysMatch": {"browserName": "chrome", "goog:chromeOptions": {
        "binary": CHROMIUM,
        "args": ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run", "--window-size=1680,1250",
                 "--hide-scrollbars", format!("--user-data-dir={}", profile.path().display())]
    }}}});
    let (status, text) = http(wd_port, "POST", "/session", Some(&caps)).unwrap();
    let v: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(status, 200, "{v}");
    let wd = WebDriver { port: wd_port, session: v["value"]["sessionId"].as_str().unwrap().to_string() };
    wd.call("POST", "/url", Some(json!({"url": base})));

    // Both views show decoded frames, and their pixels change.
    wait_for("both live views to load", 60, || {
        let v = wd.script("return ['omni-img','ptz-img'].map(id => document.getElementById(id).naturalWidth)");
        (v[0].as_u64() > Some(0) && v[1].as_u64() > Some(0)).then_some(())
    });
    for css in ["#omni-img", "#ptz-img"] {
        let first = wd.element_png(css);
        wait_for(&format!("{css} to change"), 30, || (wd.element_png(css) != first).then_some(()));
    }
    // The simulated omni camera is up: no "camera down" pill, the health panel says "up".
    wait_for("the omni camera shown as up", 20, || {
        let v = wd.script("return [document.getElementById('top-camera').hidden, document.getElementById('health-omni').textContent]");
        (v[0] == json!(true) && v[1].as_str().is_some_and(|t| t.contains("cameraup") || t.contains("camera up"))).then_some(())
    });
    let frame0 = wd.script("return document.getElementById('omni-frame').textContent");
    wait_for("the omni frame counter to advance", 30, || {
        (wd.script("return document.getElementById('omni-frame').textContent") != frame0).then_some(())
    });
    wait_for("the track table to fill", 60, || {
        (wd.script("return document.querySelectorAll('#tracks tbody tr').length").as_u64() > Some(0)).then_some(())
    });
    let first_class = wait_for("a classification in the log", 120, || {
        let v = wd.script("const r = document.querySelector('#classlog tbody tr'); return r ? r.textContent : null");
        v.as_str().map(str::to_string)
    });
    assert!(first_class.contains('#'), "{first_class}");

    // Change the target class with a real click: the PTZ panel follows the actor's state.
    for class in ["van", "pedestrian"] {
        let opt = wd.element(&format!("#target-class option[value='{class}']"));
        wd.call("POST", &format!("/element/{opt}/click"), Some(json!({})));
        wait_for(&format!("the PTZ panel to show target {class}"), 20, || {
            (wd.script("return document.getElementById('ptz-target').dataset.value") == json!(class)).then_some(())
        });
    }
    let (_, status) = http(port, "GET", "/api/status", None).unwrap();
    let status: Value = serde_json::from_str(&status).unwrap();
    assert_eq!(status["ptz"]["target_class"], "pedestrian", "the server agrees with the page");
    // A follow handed over to a new track (the scheduler's `origin_track_id`) is labelled with
    // the track it took over from: the server's own snapshot, with the job of a handover, drawn
    // by the page's renderer (a real handover needs a walker lost in a merge, not on cue).
    let mut snapshot = status["ptz"].clone();
    snapshot["job"] = json!({"mode": "follow", "track_id": 9, "since_s": 61.0, "origin_track_id": 4});
    let label = wd.script(&format!("renderPtz({snapshot}); return document.getElementById('ptz-job').textContent"));
    assert_eq!(label, json!("follow #9 (took over from #4) since 00:01:01"), "{label}");
    snapshot["job"] = json!({"mode": "follow", "track_id": 9, "since_s": 61.0, "origin_track_id": 9});
    let label = wd.script(&format!("renderPtz({snapshot}); return document.getElementById('ptz-job').textContent"));
    assert_eq!(label, json!("follow #9 since 00:01:01"), "{label}");
    save_png("dashboard.png", wd.call("GET", "/screenshot", None).as_str().unwrap());

    // The recordings panel lists the clip with its sidecar, and the page's player plays it.
    let link = wait_for("the clip in the recordings panel", 30, || {
        let v = wd.script("const a = document.querySelector('#recordings a'); return a ? a.textContent : null");
        v.as_str().map(str::to_string)
    });
    assert!(link.contains("#42 motorcycle"), "{link}");
    let a = wd.element("#recordings a");
    wd.call("POST", &format!("/element/{a}/click"), Some(json!({})));
    // The panel re-renders every 15 s: a click that hit the element just replaced is lost, so
    // the link (the new one) is clicked again while the player has no source.
    let played = wait_for("the clip to play in the page", 30, || {
        let v = wd.script(
            "const p = document.getElementById('player');
             if (!p.getAttribute('src')) { const a = document.querySelector('#recordings a'); if (a) a.click(); return null; }
             return p.readyState >= 2 && p.currentTime > 0 ? [p.videoWidth, p.videoHeight, p.duration] : null",
        );
        v.as_array().cloned()
    });
    assert_eq!((played[0].as_u64(), played[1].as_u64()), (Some(320), Some(240)), "{played:?}");
    assert!((played[2].as_f64().unwrap() - 2.0).abs() < 0.2, "duration {played:?}");
    save_png("recordings.png", &wd.element_png("#rec-panel"));

    // Follow a car, then stop the service while it records: the clip is finished, not lost.
    let opt = wd.element("#target-class option[value='car']");
    wd.call("POST", &format!("/element/{opt}/click"), Some(json!({})));
    // The click's request must reach the server before the browser closes (else the pedestrian
    // follow still running passes for the car's below).
    wait_for("the server to take target car", 20, || {
        let (_, s) = http(port, "GET", "/api/status", None).ok()?;
        let v: Value = serde_json::from_str(&s).ok()?;
        (v["ptz"]["target_class"] == "car").then_some(())
    });
    wd.call("DELETE", "", None);
    wait_for("the PTZ to follow a car", 150, || {
        let (_, s) = http(port, "GET", "/api/status", None).ok()?;
        let v: Value = serde_json::from_str(&s).ok()?;
        (v["ptz"]["mode"] == "follow").then_some(())
    });

    // Graceful shutdown: SIGTERM → PTZ home, exit 0.
    let pid = serve.0.id().to_string();
    assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    let code = wait_for("serve to exit", 30, || serve.0.try_wait().unwrap());
    while let Ok(line) = rx.recv_timeout(Duration::from_secs(2)) {
        log.push(line);
    }
    assert!(code.success(), "exit {code:?}; log:\n{}", log.join("\n"));
    assert!(log.iter().any(|l| l.contains("PTZ sent home")), "log:\n{}", log.join("\n"));
    let clips: Vec<Value> = std::fs::read_dir(&recordings)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .map(|p| serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap())
        .filter(|m: &Value| m["class"] == "car")
        .collect();
    assert!(!clips.is_empty(), "no car clip after following a car; log:\n{}", log.join("\n"));
    assert!(clips.iter().all(|m| m["frames"].as_u64() > Some(0)), "{clips:?}");
    let hidden = std::fs::read_dir(&recordings).unwrap().filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().starts_with('.')).count();
    assert_eq!(hidden, 0, "a clip was left half-written at shutdown");
}

/// Two seconds of a moving gradient, recorded as the service records a followed target.
fn write_test_clip(dir: &Path) {
    use hybridcam::class::ObjectClass;
    use hybridcam::record::{ClipEncoder, Recorder, RecorderMode};
    let mut rec = Recorder::start(dir, 25.0, 60.0, RecorderMode::Lossless, ClipEncoder::detect()).unwrap();
    let mut img = hybridcam::image::BgrImage::new(320, 240);
    for i in 0..50usize {
        for y in 0..240 {
            for x in 0..320 {
                img.set(x, y, [((x + 4 * i) % 256) as u8, (y % 256) as u8, 128]);
            }
        }
        rec.frame(i as f64 * 0.04, Some((42, ObjectClass::Motorcycle)), &img);
    }
    assert_eq!(rec.finish().unwrap().clips, 1);
}
