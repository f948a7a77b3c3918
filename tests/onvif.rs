//! The ONVIF driver against two peers on loopback:
//! - a virtual ONVIF camera built on PyPI `ipycam` (scripts/onvif-peer.py; installed by
//!   scripts/onvif-peer.sh, found through $HYBRIDCAM_ONVIF_PYTHON or the default venv) — the
//!   `PtzDriver` contract runs against it in tests/driver_contract.rs;
//! - a fault-injecting peer written here (a TcpListener that answers like a camera until told to
//!   stay silent, send a SOAP fault, hang up mid-answer or go away), for the failure paths.
//!
//! Without the ipycam venv the ipycam tests print why and pass, except under CI (`CI` set), where
//! a missing peer fails them.

use hybridcam::clock::SystemClock;
use hybridcam::driver::onvif::{OnvifCalibration, OnvifDriver, OnvifOptions};
use hybridcam::driver::onvif_msg::Generic;
use hybridcam::driver::wsse::Credentials;
use hybridcam::driver::{DriverError, PtzDriver, PtzOp, PtzPose};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

pub const PEER_USER: &str = "installer";
pub const PEER_PASSWORD: &str = "peer-secret-7";
/// The peer's head speed, generic units per second on every axis.
pub const PEER_SPEED: f64 = 0.4;

/// The calibration the tests give the ipycam peer (a dome: ±170° pan, −90..30° tilt, 1..4x).
pub fn peer_calibration() -> OnvifCalibration {
    OnvifCalibration { pan_min_deg: -170.0, pan_max_deg: 170.0, tilt_min_deg: -90.0, tilt_max_deg: 30.0, zoom_max: 4.0, zoom_points: vec![] }
}

fn peer_python() -> Option<PathBuf> {
    let p = std::env::var_os("HYBRIDCAM_ONVIF_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/var/cache/hybridcam-onvif-venv/bin/python"));
    p.exists().then_some(p)
}

/// One ipycam-based virtual camera process; killed on drop, then its working directory removed
/// (the process is killed, so it cannot clean up after itself).
pub struct IpycamPeer {
    child: Child,
    pub url: String,
    _workdir: tempfile::TempDir,
}

impl IpycamPeer {
    /// Starts a peer on a free port, or None (after saying why) when ipycam is not installed.
    pub fn start() -> Option<Self> {
        let Some(python) = peer_python() else {
            let msg = "ONVIF peer not installed: run scripts/onvif-peer.sh (or set HYBRIDCAM_ONVIF_PYTHON); skipping";
            assert!(std::env::var_os("CI").is_none(), "{msg} — but CI must run these tests");
            eprintln!("{msg}");
            return None;
        };
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/onvif-peer.py");
        let workdir = tempfile::Builder::new().prefix("onvif-peer-").tempdir().unwrap_or_else(|e| panic!("the ONVIF peer's working directory: {e}"));
        let mut child = Command::new(python)
            .arg(script)
            .args(["--port", "0", "--user", PEER_USER, "--speed", &PEER_SPEED.to_string()])
            .arg("--workdir")
            .arg(workdir.path())
            .env("ONVIF_PEER_PASSWORD", PEER_PASSWORD)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap_or_else(|e| panic!("starting the ONVIF peer: {e}"));
        let stdout = child.stdout.take().expect("piped stdout");
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            let mut line = String::new();
            let _ = BufReader::new(stdout).read_line(&mut line);
            let _ = tx.send(line);
        });
        let line = match rx.recv_timeout(Duration::from_secs(20)) {
            Ok(l) => l,
            Err(_) => {
                let _ = child.kill();
                panic!("the ONVIF peer did not start within 20 s");
            }
        };
        let Some(addr) = line.trim().strip_prefix("listening ") else {
            let _ = child.kill();
            panic!("the ONVIF peer did not start: {line:?}");
        };
        Some(Self { url: format!("http://{addr}/onvif/device_service"), child, _workdir: workdir })
    }

    pub fn credentials() -> Credentials {
        Credentials::new(PEER_USER, PEER_PASSWORD)
    }

    pub fn connect(&self, options: OnvifOptions) -> Result<OnvifDriver, DriverError> {
        OnvifDriver::connect(&self.url, Some(Self::credentials()), peer_calibration(), options, Arc::new(SystemClock::new()))
    }
}

impl Drop for IpycamPeer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Options tuned for loopback peers: short deadlines so fault tests stay fast.
pub fn test_options() -> OnvifOptions {
    OnvifOptions {
        timeout: Duration::from_millis(1500),
        retries: 1,
        retry_backoff: Duration::from_millis(20),
        settle_window_s: 0.3,
        ..OnvifOptions::default()
    }
}

/// Polls (every 50 ms, at most `max_s`) until the driver reports not moving.
fn settle(d: &mut OnvifDriver, max_s: f64) -> hybridcam::driver::PtzStatus {
    let until = Instant::now() + Duration::from_secs_f64(max_s);
    loop {
        let s = d.status().unwrap_or_else(|e| panic!("status: {e}"));
        if !s.moving {
            return s;
        }
        assert!(Instant::now() < until, "still moving after {max_s} s: {s:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn ipycam_connects_with_digest_auth_and_refuses_a_wrong_password() {
    let Some(peer) = IpycamPeer::start() else { return };
    let d = peer.connect(test_options()).unwrap_or_else(|e| panic!("connect: {e}"));
    assert_eq!(d.profile_token(), "Profile_Main");
    let c = d.configuration().expect("the profile's PTZ configuration");
    assert_eq!(c.default_absolute_pan_tilt_space.as_deref(), Some(hybridcam::driver::onvif_msg::PAN_TILT_POSITION_GENERIC));
    assert_eq!((c.pan_range, c.zoom_range), (Some((-1.0, 1.0)), Some((0.0, 1.0))));
    let dbg = format!("{d:?}");
    assert!(!dbg.contains(PEER_PASSWORD) && dbg.contains(PEER_USER), "{dbg}");

    let wrong = Credentials::new(PEER_USER, "not-the-password");
    let e = OnvifDriver::connect(&peer.url, Some(wrong), peer_calibration(), test_options(), Arc::new(SystemClock::new())).unwrap_err();
    match &e {
        DriverError::Rejected { op: PtzOp::Connect, reason } => assert!(reason.contains("not authorized"), "{reason}"),
        other => panic!("expected Rejected for a wrong password, got {other:?}"),
    }
    assert!(!e.to_string().contains("not-the-password"));
    let anonymous = OnvifDriver::connect(&peer.url, None, peer_calibration(), test_options(), Arc::new(SystemClock::new()));
    assert!(matches!(anonymous, Err(DriverError::Rejected { .. })), "{anonymous:?}");
}

#[test]
fn ipycam_relative_continuous_presets_and_unsupported_calls() {
    let Some(peer) = IpycamPeer::start() else { return };
    let mut d = peer.connect(test_options()).unwrap_or_else(|e| panic!("connect: {e}"));
    // Relative: +34° pan (0.2 generic), −12° tilt, 2x zoom from home (0°, −30°, 1x).
    d.move_relative(34.0, -12.0, 2.0).unwrap_or_else(|e| panic!("relative: {e}"));
    let s = settle(&mut d, 3.0);
    assert!(s.pose.approx_eq(&PtzPose::new(34.0, -42.0, 2.0), 0.3, 0.01), "{s:?}");
    // Presets: store here, go elsewhere, come back.
    let token = d.set_preset("gate").unwrap_or_else(|e| panic!("set preset: {e}"));
    let presets = d.presets().unwrap_or_else(|e| panic!("presets: {e}"));
    let (_, pose) = presets.iter().find(|(p, _)| p.token == token).expect("the stored preset is listed");
    assert!(pose.expect("preset position").approx_eq(&s.pose, 0.3, 0.01), "{presets:?}");
    d.move_absolute(PtzPose::new(-20.0, -30.0, 1.0)).unwrap();
    settle(&mut d, 3.0);
    d.goto_preset(&token).unwrap();
    let back = settle(&mut d, 3.0);
    assert!(back.pose.approx_eq(&s.pose, 0.3, 0.01), "{back:?} vs {s:?}");
    // Continuous: pan right until stopped.
    d.move_continuous(Generic { pan: 0.5, tilt: 0.0, zoom: 0.0 }, Some(Duration::from_secs(5))).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let mid = d.status().unwrap();
    assert!(mid.moving && mid.pose.pan_deg > back.pose.pan_deg + 3.0, "{mid:?}");
    d.stop().unwrap();
    let stopped = settle(&mut d, 2.0);
    assert!(stopped.pose.pan_deg >= mid.pose.pan_deg);
    assert!(matches!(
        d.move_continuous(Generic { pan: 1.5, tilt: 0.0, zoom: 0.0 }, None),
        Err(DriverError::OutOfRange { field: "pan_velocity", .. })
    ));
    // ipycam has no SetHomePosition: it answers with a SOAP fault (in a 200 OK).
    match d.set_home_position() {
        Err(DriverError::Rejected { op: PtzOp::Preset, reason }) => assert!(reason.contains("not supported"), "{reason}"),
        other => panic!("expected a rejection, got {other:?}"),
    }
    assert!(d.status().is_ok(), "a refused call leaves the driver usable");
}

// ---- the fault-injecting peer --------------------------------------------------------------

/// What the fault peer does with the next requests.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Behaviour {
    /// Answers like a camera at a fixed pose.
    Normal,
    /// Reads the request and never answers (until the client gives up).
    Silent,
    /// Silent on move commands only, answers everything else.
    SilentOnMoves,
    /// Answers PTZ operations with a SOAP fault `ter:InvalidPosition` (HTTP 400).
    Fault,
    /// Sends the header and half the announced body, then closes.
    CloseMidResponse,
}

/// A minimal camera on a TcpListener whose behaviour the test switches.
pub struct FaultPeer {
    addr: SocketAddr,
    behaviour: Arc<Mutex<Behaviour>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    /// Requests received, by SOAP action's last path segment.
    pub seen: Arc<Mutex<Vec<String>>>,
}

fn read_request(s: &mut TcpStream) -> Option<(String, String)> {
    let mut raw = Vec::new();
    let mut buf = [0u8; 4096];
    let head_end = loop {
        let n = s.read(&mut buf).ok()?;
        if n == 0 {
            return None;
        }
        raw.extend_from_slice(&buf[..n]);
        if let Some(i) = raw.windows(4).position(|w| w == b"\r\n\r\n") {
            break i + 4;
        }
    };
    let head = String::from_utf8_lossy(&raw[..head_end]).to_string();
    let len: usize = head
        .lines()
        .find_map(|l| l.to_ascii_lowercase().strip_prefix("content-length:").map(|v| v.trim().parse().unwrap_or(0)))
        .unwrap_or(0);
    while raw.len() < head_end + len {
        let n = s.read(&mut buf).ok()?;
        if n == 0 {
            return None;
        }
        raw.extend_from_slice(&buf[..n]);
    }
    let action = head
        .lines()
        .find_map(|l| l.strip_prefix("SOAPAction: "))
        .map(|a| a.trim().trim_matches('"').rsplit('/').next().unwrap_or("").to_string())
        .unwrap_or_default();
    Some((action, String::from_utf8_lossy(&raw[head_end..]).to_string()))
}

fn envelope(body: &str) -> String {
    format!(
        "<?xml version=\"1.0\"?><SOAP-ENV:Envelope xmlns:SOAP-ENV=\"http://www.w3.org/2003/05/soap-envelope\" \
         xmlns:tds=\"http://www.onvif.org/ver10/device/wsdl\" xmlns:trt=\"http://www.onvif.org/ver10/media/wsdl\" \
         xmlns:tptz=\"http://www.onvif.org/ver20/ptz/wsdl\" xmlns:tt=\"http://www.onvif.org/ver10/schema\" \
         xmlns:ter=\"http://www.onvif.org/ver10/error\"><SOAP-ENV:Body>{body}</SOAP-ENV:Body></SOAP-ENV:Envelope>"
    )
}

fn normal_answer(action: &str, addr: SocketAddr) -> String {
    let body = match action {
        "GetSystemDateAndTime" => "<tds:GetSystemDateAndTimeResponse/>".to_string(),
        "GetServices" => format!(
            "<tds:GetServicesResponse><tds:Service><tds:Namespace>http://www.onvif.org/ver10/media/wsdl</tds:Namespace>\
             <tds:XAddr>http://{addr}/onvif/Media</tds:XAddr></tds:Service><tds:Service>\
             <tds:Namespace>http://www.onvif.org/ver20/ptz/wsdl</tds:Namespace><tds:XAddr>http://{addr}/onvif/PTZ</tds:XAddr>\
             </tds:Service></tds:GetServicesResponse>"
        ),
        "GetProfiles" => "<trt:GetProfilesResponse><trt:Profiles token=\"prof0\"><tt:Name>main</tt:Name>\
             <tt:PTZConfiguration token=\"ptz0\"><tt:PanTiltLimits><tt:Range><tt:XRange><tt:Min>-1</tt:Min><tt:Max>1</tt:Max></tt:XRange>\
             <tt:YRange><tt:Min>-1</tt:Min><tt:Max>1</tt:Max></tt:YRange></tt:Range></tt:PanTiltLimits></tt:PTZConfiguration>\
             </trt:Profiles></trt:GetProfilesResponse>"
            .to_string(),
        "GetStatus" => "<tptz:GetStatusResponse><tptz:PTZStatus><tt:Position><tt:PanTilt x=\"0.25\" y=\"0.5\"/><tt:Zoom x=\"0\"/>\
             </tt:Position><tt:MoveStatus><tt:PanTilt>IDLE</tt:PanTilt><tt:Zoom>IDLE</tt:Zoom></tt:MoveStatus></tptz:PTZStatus>\
             </tptz:GetStatusResponse>"
            .to_string(),
        other => format!("<tptz:{other}Response/>"),
    };
    envelope(&body)
}

fn respond(s: &mut TcpStream, status: &str, body: &str) {
    let _ = write!(s, "HTTP/1.1 {status}\r\nContent-Type: application/soap+xml\r\nContent-Length: {}\r\n\r\n{body}", body.len());
}

fn serve(mut s: TcpStream, behaviour: Behaviour, addr: SocketAddr, seen: &Mutex<Vec<String>>, stop: &AtomicBool) {
    let _ = s.set_read_timeout(Some(Duration::from_secs(5)));
    let Some((action, _body)) = read_request(&mut s) else { return };
    seen.lock().unwrap().push(action.clone());
    let is_ptz_op = !matches!(action.as_str(), "GetSystemDateAndTime" | "GetServices" | "GetCapabilities" | "GetProfiles");
    let behaviour = match behaviour {
        Behaviour::SilentOnMoves if action.ends_with("Move") => Behaviour::Silent,
        Behaviour::SilentOnMoves => Behaviour::Normal,
        b => b,
    };
    match behaviour {
        Behaviour::Normal | Behaviour::SilentOnMoves => respond(&mut s, "200 OK", &normal_answer(&action, addr)),
        Behaviour::Fault if is_ptz_op => respond(
            &mut s,
            "400 Bad Request",
            &envelope(
                "<SOAP-ENV:Fault><SOAP-ENV:Code><SOAP-ENV:Value>SOAP-ENV:Sender</SOAP-ENV:Value><SOAP-ENV:Subcode>\
                 <SOAP-ENV:Value>ter:InvalidArgVal</SOAP-ENV:Value><SOAP-ENV:Subcode><SOAP-ENV:Value>ter:InvalidPosition</SOAP-ENV:Value>\
                 </SOAP-ENV:Subcode></SOAP-ENV:Subcode></SOAP-ENV:Code><SOAP-ENV:Reason><SOAP-ENV:Text xml:lang=\"en\">\
                 The requested position is out of bounds.</SOAP-ENV:Text></SOAP-ENV:Reason></SOAP-ENV:Fault>",
            ),
        ),
        Behaviour::Fault => respond(&mut s, "200 OK", &normal_answer(&action, addr)),
        Behaviour::Silent => {
            // Hold the connection open without a byte until the client hangs up or the test ends.
            let _ = s.set_read_timeout(Some(Duration::from_millis(50)));
            let mut b = [0u8; 64];
            while !stop.load(Ordering::Relaxed) {
                match s.read(&mut b) {
                    Ok(0) => return,
                    Ok(_) => {}
                    Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
                    Err(_) => return,
                }
            }
        }
        Behaviour::CloseMidResponse => {
            let body = normal_answer(&action, addr);
            let _ = write!(s, "HTTP/1.1 200 OK\r\nContent-Length: {}\r\n\r\n{}", body.len(), &body[..body.len() / 2]);
            let _ = s.flush();
        }
    }
}

impl FaultPeer {
    pub fn start(behaviour: Behaviour) -> Self {
        Self::start_on("127.0.0.1:0".parse().unwrap(), behaviour)
    }

    /// Binds `addr` (port 0 = any free port); used again by [`FaultPeer::restart`].
    fn start_on(addr: SocketAddr, behaviour: Behaviour) -> Self {
        let listener = TcpListener::bind(addr).unwrap_or_else(|e| panic!("bind {addr}: {e}"));
        listener.set_nonblocking(true).unwrap();
        let addr = listener.local_addr().unwrap();
        let behaviour = Arc::new(Mutex::new(behaviour));
        let stop = Arc::new(AtomicBool::new(false));
        let seen = Arc::new(Mutex::new(Vec::new()));
        let (b, st, sn) = (behaviour.clone(), stop.clone(), seen.clone());
        let thread = std::thread::spawn(move || {
            let mut workers = Vec::new();
            while !st.load(Ordering::Relaxed) {
                match listener.accept() {
                    Ok((s, _)) => {
                        let _ = s.set_nonblocking(false);
                        let now = *b.lock().unwrap();
                        let (sn, st) = (sn.clone(), st.clone());
                        workers.push(std::thread::spawn(move || serve(s, now, addr, &sn, &st)));
                    }
                    Err(_) => std::thread::sleep(Duration::from_millis(5)),
                }
            }
            for w in workers {
                let _ = w.join();
            }
        });
        Self { addr, behaviour, stop, thread: Some(thread), seen }
    }

    pub fn url(&self) -> String {
        format!("http://{}/onvif/device_service", self.addr)
    }

    pub fn set(&self, b: Behaviour) {
        *self.behaviour.lock().unwrap() = b;
    }

    /// Stops listening (connections are refused) and returns the address to restart on.
    pub fn shut_down(mut self) -> SocketAddr {
        self.halt();
        self.addr
    }

    fn halt(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }

    pub fn restart(addr: SocketAddr) -> Self {
        Self::start_on(addr, Behaviour::Normal)
    }
}

impl Drop for FaultPeer {
    fn drop(&mut self) {
        self.halt();
    }
}

fn fault_options() -> OnvifOptions {
    OnvifOptions { timeout: Duration::from_millis(300), retries: 1, retry_backoff: Duration::from_millis(10), ..test_options() }
}

fn connect_fault_peer(peer: &FaultPeer) -> OnvifDriver {
    let creds = Some(Credentials::new("u", "p"));
    OnvifDriver::connect(&peer.url(), creds, peer_calibration(), fault_options(), Arc::new(SystemClock::new()))
        .unwrap_or_else(|e| panic!("connect to the fault peer: {e}"))
}

#[test]
fn fault_peer_timeout_is_a_timeout_naming_the_op_and_idempotent_calls_are_retried() {
    let peer = FaultPeer::start(Behaviour::Normal);
    let mut d = connect_fault_peer(&peer);
    assert_eq!(d.profile_token(), "prof0");
    let s = d.status().unwrap();
    assert!((s.pose.pan_deg - 42.5).abs() < 1e-9 && (s.pose.tilt_deg - 0.0).abs() < 1e-9, "{s:?}");
    peer.seen.lock().unwrap().clear();
    peer.set(Behaviour::Silent);
    let t0 = Instant::now();
    assert_eq!(d.status(), Err(DriverError::Timeout { op: PtzOp::Status, after_s: 0.3 }));
    let took = t0.elapsed().as_secs_f64();
    assert!((0.55..2.0).contains(&took), "two attempts of 0.3 s took {took:.2} s");
    assert_eq!(peer.seen.lock().unwrap().iter().filter(|a| *a == "GetStatus").count(), 2, "GetStatus retried once");
    // A relative move is never repeated: one attempt only.
    peer.seen.lock().unwrap().clear();
    peer.set(Behaviour::SilentOnMoves);
    let e = d.move_relative(1.0, 0.0, 1.0).unwrap_err();
    assert!(matches!(e, DriverError::Timeout { op: PtzOp::MoveRelative, .. }), "{e:?}");
    assert_eq!(peer.seen.lock().unwrap().iter().filter(|a| *a == "RelativeMove").count(), 1);
    // An absolute move is idempotent: retried.
    assert!(matches!(d.move_absolute(PtzPose::new(5.0, 0.0, 1.0)), Err(DriverError::Timeout { op: PtzOp::MoveAbsolute, .. })));
    assert_eq!(peer.seen.lock().unwrap().iter().filter(|a| *a == "AbsoluteMove").count(), 2);
    peer.set(Behaviour::Normal);
    assert!(d.status().is_ok(), "works again once the peer answers");
}

#[test]
fn fault_peer_soap_fault_is_a_rejection_with_the_onvif_code() {
    let peer = FaultPeer::start(Behaviour::Normal);
    let mut d = connect_fault_peer(&peer);
    peer.set(Behaviour::Fault);
    match d.move_absolute(PtzPose::new(10.0, 0.0, 2.0)) {
        Err(DriverError::Rejected { op: PtzOp::MoveAbsolute, reason }) => {
            assert!(reason.contains("ter:InvalidPosition") && reason.contains("out of bounds"), "{reason}")
        }
        other => panic!("expected a rejection, got {other:?}"),
    }
    assert!(matches!(d.home(), Err(DriverError::Rejected { op: PtzOp::Home, .. })));
    assert_eq!(peer.seen.lock().unwrap().iter().filter(|a| *a == "AbsoluteMove").count(), 1, "a fault is not retried");
    peer.set(Behaviour::Normal);
    d.move_absolute(PtzPose::new(10.0, 0.0, 2.0)).unwrap();
}

#[test]
fn fault_peer_closing_mid_response_then_going_away_then_coming_back() {
    let peer = FaultPeer::start(Behaviour::Normal);
    let mut d = connect_fault_peer(&peer);
    peer.set(Behaviour::CloseMidResponse);
    match d.stop() {
        Err(DriverError::Transport { op: PtzOp::Stop, detail }) => assert!(detail.contains("mid-response"), "{detail}"),
        other => panic!("expected a transport error, got {other:?}"),
    }
    let addr = peer.shut_down();
    let e = d.status().unwrap_err();
    assert!(matches!(e, DriverError::Transport { op: PtzOp::Status, .. }) && e.is_transient(), "{e:?}");
    let back = FaultPeer::restart(addr);
    let s = d.status().unwrap_or_else(|e| panic!("after the peer came back: {e}"));
    assert!(!s.moving);
    d.stop().unwrap();
    drop(back);
}

// ---- the command line ----------------------------------------------------------------------

fn hybridcam(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_hybridcam"));
    c.args(args).env("HYBRIDCAM_LOG", "warn");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().unwrap_or_else(|e| panic!("running hybridcam: {e}"))
}

fn json_line(out: &Output) -> serde_json::Value {
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "stdout: {text}\nstderr: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("{e}: {text}"))
}

#[test]
fn cli_ptz_status_move_home_stop_against_ipycam() {
    let Some(peer) = IpycamPeer::start() else { return };
    let dir = tempfile::tempdir().unwrap();
    let cal = dir.path().join("dome.toml");
    std::fs::write(&cal, toml::to_string(&peer_calibration()).unwrap()).unwrap();
    let cal = cal.to_str().unwrap();
    let env = [("DOME_PW", PEER_PASSWORD)];
    let base = ["ptz", "--onvif", peer.url.as_str(), "--user", PEER_USER, "--password-env", "DOME_PW", "--calibration", cal];
    let run = |extra: &[&str]| hybridcam(&[&base[..], extra].concat(), &env);

    let s = json_line(&run(&["status"]));
    assert_eq!((s["pan_deg"].as_f64(), s["tilt_deg"].as_f64(), s["zoom"].as_f64(), s["moving"].as_bool()), (Some(0.0), Some(-30.0), Some(1.0), Some(false)), "{s}");
    let s = json_line(&run(&["move", "-34", "-42", "2", "--wait", "5"]));
    let pose = PtzPose::new(s["pan_deg"].as_f64().unwrap(), s["tilt_deg"].as_f64().unwrap(), s["zoom"].as_f64().unwrap());
    assert!(pose.approx_eq(&PtzPose::new(-34.0, -42.0, 2.0), 0.3, 0.01) && s["moving"] == false, "{s}");
    let s = json_line(&run(&["home"]));
    assert_eq!(s["moving"], true, "right after the command: {s}");
    let s = json_line(&run(&["stop"]));
    assert!(s["pan_deg"].as_f64().unwrap() > -34.0, "home then stop: still at the start: {s}");

    // Refusals: out of range (nothing sent), a wrong password, a missing password variable.
    let out = run(&["move", "0", "60", "1"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("tilt_deg = 60 is outside [-90, 30]"));
    let out = hybridcam(&[&base[..], &["status"]].concat(), &[("DOME_PW", "wrong-pw")]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("not authorized") && err.contains("password") && !err.contains("wrong-pw"), "{err}");
    let out = hybridcam(&[&base[..], &["status"]].concat(), &[]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("DOME_PW"), "names the unset variable");
}

#[test]
fn cli_ptz_fails_clearly_when_the_camera_does_not_answer() {
    let peer = FaultPeer::start(Behaviour::Silent);
    let url = peer.url();
    let t0 = Instant::now();
    let out = hybridcam(&["ptz", "--onvif", &url, "--timeout", "0.3", "status"], &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("connect") && err.contains("no answer after 0.30 s") && err.contains(&url), "{err}");
    assert!(!err.contains("panicked"));
    assert!(t0.elapsed() < Duration::from_secs(5));
    let addr = peer.shut_down();
    let out = hybridcam(&["ptz", "--onvif", &format!("http://{addr}"), "status"], &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1));
    assert!(err.contains("refused"), "{err}");
    let out = hybridcam(&["ptz", "--onvif", "https://cam.example/onvif", "status"], &[]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("https is not supported"));
}
