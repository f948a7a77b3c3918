//! The ONVIF messages the driver exchanges, named as in the WSDLs (device ver10, media ver10,
//! PTZ ver20): request bodies to send and the few fields read back from the answers.
//!
//! Positions here are in the camera's *generic* spaces (pan/tilt −1..1, zoom 0..1, speeds 0..1,
//! velocities −1..1); the driver converts to degrees through the camera's calibration.

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use super::xml::{escape, Element};

pub const DEVICE_NS: &str = "http://www.onvif.org/ver10/device/wsdl";
pub const MEDIA_NS: &str = "http://www.onvif.org/ver10/media/wsdl";
pub const PTZ_NS: &str = "http://www.onvif.org/ver20/ptz/wsdl";
pub const SCHEMA_NS: &str = "http://www.onvif.org/ver10/schema";
pub const PAN_TILT_POSITION_GENERIC: &str = "http://www.onvif.org/ver10/tptz/PanTiltSpaces/PositionGenericSpace";
pub const ZOOM_POSITION_GENERIC: &str = "http://www.onvif.org/ver10/tptz/ZoomSpaces/PositionGenericSpace";
pub const PAN_TILT_TRANSLATION_GENERIC: &str = "http://www.onvif.org/ver10/tptz/PanTiltSpaces/TranslationGenericSpace";
pub const ZOOM_TRANSLATION_GENERIC: &str = "http://www.onvif.org/ver10/tptz/ZoomSpaces/TranslationGenericSpace";
pub const PAN_TILT_VELOCITY_GENERIC: &str = "http://www.onvif.org/ver10/tptz/PanTiltSpaces/VelocityGenericSpace";
pub const ZOOM_VELOCITY_GENERIC: &str = "http://www.onvif.org/ver10/tptz/ZoomSpaces/VelocityGenericSpace";
pub const PAN_TILT_SPEED_GENERIC: &str = "http://www.onvif.org/ver10/tptz/PanTiltSpaces/GenericSpeedSpace";
pub const ZOOM_SPEED_GENERIC: &str = "http://www.onvif.org/ver10/tptz/ZoomSpaces/ZoomGenericSpeedSpace";

/// A pan/tilt/zoom triple in one of the camera's generic spaces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Generic {
    pub pan: f64,
    pub tilt: f64,
    pub zoom: f64,
}

/// One request: the SOAP action URI and the operation element.
#[derive(Debug, Clone, PartialEq)]
pub struct Request {
    pub action: String,
    pub body: String,
}

fn request(ns: &str, prefix: &str, op: &str, inner: &str) -> Request {
    let schema = if inner.contains("tt:") { format!(" xmlns:tt=\"{SCHEMA_NS}\"") } else { String::new() };
    Request {
        action: format!("{ns}/{op}"),
        body: format!("<{prefix}:{op} xmlns:{prefix}=\"{ns}\"{schema}>{inner}</{prefix}:{op}>"),
    }
}

fn ptz(op: &str, inner: &str) -> Request {
    request(PTZ_NS, "tptz", op, inner)
}

fn token(profile: &str) -> String {
    format!("<tptz:ProfileToken>{}</tptz:ProfileToken>", escape(profile))
}

/// A `tt:PTZVector` / `tt:PTZSpeed` body: PanTilt and Zoom with their spaces.
fn vector(element: &str, v: Generic, pan_tilt_space: &str, zoom_space: &str) -> String {
    format!(
        "<tptz:{element}><tt:PanTilt x=\"{}\" y=\"{}\" space=\"{pan_tilt_space}\"/><tt:Zoom x=\"{}\" space=\"{zoom_space}\"/></tptz:{element}>",
        v.pan, v.tilt, v.zoom
    )
}

fn speed(s: Option<Generic>) -> String {
    s.map(|s| vector("Speed", s, PAN_TILT_SPEED_GENERIC, ZOOM_SPEED_GENERIC)).unwrap_or_default()
}

pub fn get_system_date_and_time() -> Request {
    request(DEVICE_NS, "tds", "GetSystemDateAndTime", "")
}

pub fn get_services() -> Request {
    request(DEVICE_NS, "tds", "GetServices", "<tds:IncludeCapability>false</tds:IncludeCapability>")
}

pub fn get_capabilities() -> Request {
    request(DEVICE_NS, "tds", "GetCapabilities", "<tds:Category>All</tds:Category>")
}

pub fn get_profiles() -> Request {
    request(MEDIA_NS, "trt", "GetProfiles", "")
}

pub fn get_configurations() -> Request {
    ptz("GetConfigurations", "")
}

pub fn absolute_move(profile: &str, position: Generic, speed_: Option<Generic>) -> Request {
    let pos = vector("Position", position, PAN_TILT_POSITION_GENERIC, ZOOM_POSITION_GENERIC);
    ptz("AbsoluteMove", &format!("{}{pos}{}", token(profile), speed(speed_)))
}

pub fn relative_move(profile: &str, translation: Generic, speed_: Option<Generic>) -> Request {
    let tr = vector("Translation", translation, PAN_TILT_TRANSLATION_GENERIC, ZOOM_TRANSLATION_GENERIC);
    ptz("RelativeMove", &format!("{}{tr}{}", token(profile), speed(speed_)))
}

/// `timeout`: the camera stops by itself after this long (xs:duration), a safety net should the
/// Stop never arrive.
pub fn continuous_move(profile: &str, velocity: Generic, timeout: Option<Duration>) -> Request {
    let v = vector("Velocity", velocity, PAN_TILT_VELOCITY_GENERIC, ZOOM_VELOCITY_GENERIC);
    let t = timeout.map(|t| format!("<tptz:Timeout>PT{}S</tptz:Timeout>", t.as_secs_f64())).unwrap_or_default();
    ptz("ContinuousMove", &format!("{}{v}{t}", token(profile)))
}

pub fn stop(profile: &str) -> Request {
    ptz("Stop", &format!("{}<tptz:PanTilt>true</tptz:PanTilt><tptz:Zoom>true</tptz:Zoom>", token(profile)))
}

pub fn get_status(profile: &str) -> Request {
    ptz("GetStatus", &token(profile))
}

pub fn goto_home_position(profile: &str, speed_: Option<Generic>) -> Request {
    ptz("GotoHomePosition", &format!("{}{}", token(profile), speed(speed_)))
}

pub fn set_home_position(profile: &str) -> Request {
    ptz("SetHomePosition", &token(profile))
}

pub fn get_presets(profile: &str) -> Request {
    ptz("GetPresets", &token(profile))
}

pub fn goto_preset(profile: &str, preset: &str, speed_: Option<Generic>) -> Request {
    let p = format!("<tptz:PresetToken>{}</tptz:PresetToken>", escape(preset));
    ptz("GotoPreset", &format!("{}{p}{}", token(profile), speed(speed_)))
}

pub fn set_preset(profile: &str, name: &str) -> Request {
    ptz("SetPreset", &format!("{}<tptz:PresetName>{}</tptz:PresetName>", token(profile), escape(name)))
}

// ---- answers -------------------------------------------------------------------------------

/// Where the camera's media and PTZ services are.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ServiceUrls {
    pub media: Option<String>,
    pub ptz: Option<String>,
}

/// From a GetServicesResponse (Service{Namespace, XAddr}) or a GetCapabilitiesResponse
/// (Capabilities{Media{XAddr}, PTZ{XAddr}}).
pub fn service_urls(answer: &Element) -> ServiceUrls {
    let mut urls = ServiceUrls::default();
    for s in answer.children_named("Service") {
        let ns = s.child("Namespace").map(Element::trimmed).unwrap_or("");
        let addr = s.child("XAddr").map(|x| x.trimmed().to_string());
        if ns.starts_with("http://www.onvif.org/ver10/media/wsdl") {
            urls.media = addr;
        } else if ns.starts_with("http://www.onvif.org/ver20/ptz/wsdl") {
            urls.ptz = addr;
        }
    }
    if let Some(caps) = answer.child("Capabilities") {
        let xaddr = |name| caps.path(&[name, "XAddr"]).map(|x| x.trimmed().to_string());
        urls.media = urls.media.or_else(|| xaddr("Media"));
        urls.ptz = urls.ptz.or_else(|| xaddr("PTZ"));
    }
    urls
}

/// The camera's UTC clock from a GetSystemDateAndTimeResponse.
pub fn system_time(answer: &Element) -> Option<SystemTime> {
    let utc = answer.find("UTCDateTime")?;
    let num = |path: &[&str]| utc.path(path).and_then(|e| e.trimmed().parse::<i64>().ok());
    let (y, mo, d) = (num(&["Date", "Year"])?, num(&["Date", "Month"])?, num(&["Date", "Day"])?);
    let (h, mi, s) = (num(&["Time", "Hour"])?, num(&["Time", "Minute"])?, num(&["Time", "Second"])?);
    if !(1..=12).contains(&mo) || !(1..=31).contains(&d) || !(0..24).contains(&h) || !(0..60).contains(&mi) || !(0..=60).contains(&s) {
        return None;
    }
    // Days from civil (H. Hinnant), proleptic Gregorian.
    let yy = if mo <= 2 { y - 1 } else { y };
    let era = yy.div_euclid(400);
    let yoe = yy - era * 400;
    let mp = (mo + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    let secs = days * 86_400 + h * 3600 + mi * 60 + s;
    u64::try_from(secs).ok().map(|s| UNIX_EPOCH + Duration::from_secs(s))
}

/// Limits and default spaces of a PTZ configuration (in a profile or GetConfigurationsResponse).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PtzConfiguration {
    pub token: String,
    pub default_absolute_pan_tilt_space: Option<String>,
    pub default_absolute_zoom_space: Option<String>,
    pub pan_range: Option<(f64, f64)>,
    pub tilt_range: Option<(f64, f64)>,
    pub zoom_range: Option<(f64, f64)>,
}

fn range(el: Option<&Element>) -> Option<(f64, f64)> {
    let el = el?;
    let v = |n| el.child(n).and_then(|e| e.trimmed().parse::<f64>().ok()).filter(|v| v.is_finite());
    Some((v("Min")?, v("Max")?))
}

pub fn ptz_configuration(c: &Element) -> PtzConfiguration {
    let text = |names: &[&str]| names.iter().find_map(|n| c.child(n)).map(|e| e.trimmed().to_string());
    let pt = c.path(&["PanTiltLimits", "Range"]);
    PtzConfiguration {
        token: c.attr("token").unwrap_or("").to_string(),
        // The ONVIF schema spells this element "PantTilt"; accept the obvious fix as well.
        default_absolute_pan_tilt_space: text(&["DefaultAbsolutePantTiltPositionSpace", "DefaultAbsolutePanTiltPositionSpace"]),
        default_absolute_zoom_space: text(&["DefaultAbsoluteZoomPositionSpace"]),
        pan_range: range(pt.and_then(|r| r.child("XRange"))),
        tilt_range: range(pt.and_then(|r| r.child("YRange"))),
        zoom_range: range(c.path(&["ZoomLimits", "Range", "XRange"])),
    }
}

/// A media profile.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    pub token: String,
    pub name: String,
    pub ptz: Option<PtzConfiguration>,
}

/// The profiles of a GetProfilesResponse, in the camera's order.
pub fn profiles(answer: &Element) -> Vec<Profile> {
    answer
        .children_named("Profiles")
        .filter_map(|p| {
            Some(Profile {
                token: p.attr("token")?.to_string(),
                name: p.child("Name").map(|n| n.trimmed().to_string()).unwrap_or_default(),
                ptz: p.child("PTZConfiguration").map(ptz_configuration),
            })
        })
        .collect()
}

/// The PTZ configurations of a GetConfigurationsResponse.
pub fn configurations(answer: &Element) -> Vec<PtzConfiguration> {
    answer.children_named("PTZConfiguration").map(ptz_configuration).collect()
}

/// What MoveStatus says about one axis group.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MoveState {
    Idle,
    Moving,
    /// Absent, `UNKNOWN`, or anything else (ipycam sends an unfilled template placeholder).
    Unknown,
}

impl MoveState {
    fn parse(s: Option<&str>) -> Self {
        match s.map(str::trim) {
            Some(v) if v.eq_ignore_ascii_case("IDLE") => MoveState::Idle,
            Some(v) if v.eq_ignore_ascii_case("MOVING") => MoveState::Moving,
            _ => MoveState::Unknown,
        }
    }
}

/// A GetStatusResponse's PTZStatus.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraStatus {
    pub position: Generic,
    pub pan_tilt: MoveState,
    pub zoom: MoveState,
    pub utc_time: Option<String>,
}

/// Why a GetStatusResponse could not be read.
pub type StatusProblem = &'static str;

fn coord(el: Option<&Element>, attr: &str) -> Option<f64> {
    el?.attr(attr)?.trim().parse::<f64>().ok().filter(|v| v.is_finite())
}

pub fn status(answer: &Element) -> Result<CameraStatus, StatusProblem> {
    let st = answer.child("PTZStatus").ok_or("no PTZStatus")?;
    let pos = st.child("Position").ok_or("no PTZStatus/Position (the camera does not report its position)")?;
    let pt = pos.child("PanTilt");
    let position = Generic {
        pan: coord(pt, "x").ok_or("no numeric Position/PanTilt@x")?,
        tilt: coord(pt, "y").ok_or("no numeric Position/PanTilt@y")?,
        zoom: coord(pos.child("Zoom"), "x").ok_or("no numeric Position/Zoom@x")?,
    };
    let (pan_tilt, zoom) = match st.child("MoveStatus") {
        // ver20: MoveStatus{PanTilt, Zoom}; some old firmware puts one enum value directly.
        Some(ms) if ms.children.is_empty() => {
            let s = MoveState::parse(Some(ms.trimmed()));
            (s, s)
        }
        Some(ms) => (MoveState::parse(ms.child("PanTilt").map(Element::trimmed)), MoveState::parse(ms.child("Zoom").map(Element::trimmed))),
        None => (MoveState::Unknown, MoveState::Unknown),
    };
    Ok(CameraStatus { position, pan_tilt, zoom, utc_time: st.child("UtcTime").map(|u| u.trimmed().to_string()) })
}

/// A stored preset.
#[derive(Debug, Clone, PartialEq)]
pub struct Preset {
    pub token: String,
    pub name: String,
    pub position: Option<Generic>,
}

pub fn presets(answer: &Element) -> Vec<Preset> {
    answer
        .children_named("Preset")
        .filter_map(|p| {
            let pos = p.child("PTZPosition");
            let position = pos.and_then(|pos| {
                let pt = pos.child("PanTilt");
                Some(Generic { pan: coord(pt, "x")?, tilt: coord(pt, "y")?, zoom: coord(pos.child("Zoom"), "x")? })
            });
            Some(Preset {
                token: p.attr("token")?.to_string(),
                name: p.child("Name").map(|n| n.trimmed().to_string()).unwrap_or_default(),
                position,
            })
        })
        .collect()
}

/// The token a SetPresetResponse returns.
pub fn preset_token(answer: &Element) -> Option<String> {
    answer.child("PresetToken").map(|t| t.trimmed().to_string()).filter(|t| !t.is_empty())
}

#[cfg(test)]
mod tests {
    use super::super::xml::parse;
    use super::*;

    /// Parses a request body and checks it is the named operation in the PTZ namespace.
    fn op(r: &Request, name: &str) -> Element {
        assert_eq!(r.action, format!("{PTZ_NS}/{name}"));
        assert!(r.body.starts_with(&format!("<tptz:{name} xmlns:tptz=\"{PTZ_NS}\"")), "{}", r.body);
        let el = parse(&r.body).unwrap();
        assert_eq!(el.name, name);
        el
    }

    #[test]
    fn absolute_move_matches_the_ptz_wsdl() {
        let r = absolute_move("Profile_1", Generic { pan: 0.5, tilt: -0.25, zoom: 0.125 }, Some(Generic { pan: 1.0, tilt: 1.0, zoom: 1.0 }));
        let el = op(&r, "AbsoluteMove");
        // AbsoluteMove{ProfileToken, Position: tt:PTZVector{PanTilt, Zoom}, Speed: tt:PTZSpeed}.
        let names: Vec<&str> = el.children.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["ProfileToken", "Position", "Speed"]);
        assert_eq!(el.child("ProfileToken").unwrap().text, "Profile_1");
        let pt = el.path(&["Position", "PanTilt"]).unwrap();
        assert_eq!((pt.attr("x"), pt.attr("y"), pt.attr("space")), (Some("0.5"), Some("-0.25"), Some(PAN_TILT_POSITION_GENERIC)));
        let z = el.path(&["Position", "Zoom"]).unwrap();
        assert_eq!((z.attr("x"), z.attr("space")), (Some("0.125"), Some(ZOOM_POSITION_GENERIC)));
        assert_eq!(el.path(&["Speed", "PanTilt"]).unwrap().attr("space"), Some(PAN_TILT_SPEED_GENERIC));
        // The vector's members are schema (tt) elements, the operation's are tptz elements.
        assert!(r.body.contains(&format!("xmlns:tt=\"{SCHEMA_NS}\"")));
        assert!(r.body.contains("<tptz:Position><tt:PanTilt "), "{}", r.body);
        assert!(!absolute_move("p", Generic { pan: 0.0, tilt: 0.0, zoom: 0.0 }, None).body.contains("Speed"));
    }

    #[test]
    fn other_ptz_operations_match_the_wsdl() {
        let g = Generic { pan: 0.1, tilt: 0.2, zoom: -0.3 };
        let el = op(&relative_move("p", g, None), "RelativeMove");
        assert_eq!(el.path(&["Translation", "PanTilt"]).unwrap().attr("space"), Some(PAN_TILT_TRANSLATION_GENERIC));
        let el = op(&continuous_move("p", g, Some(Duration::from_millis(1500))), "ContinuousMove");
        assert_eq!(el.path(&["Velocity", "Zoom"]).unwrap().attr("x"), Some("-0.3"));
        assert_eq!(el.child("Timeout").unwrap().text, "PT1.5S");
        let el = op(&stop("p"), "Stop");
        assert_eq!((el.child("PanTilt").unwrap().text.as_str(), el.child("Zoom").unwrap().text.as_str()), ("true", "true"));
        for (r, name) in [
            (get_status("p&q"), "GetStatus"),
            (goto_home_position("p&q", None), "GotoHomePosition"),
            (set_home_position("p&q"), "SetHomePosition"),
            (get_presets("p&q"), "GetPresets"),
        ] {
            let el = op(&r, name);
            assert_eq!(el.children.len(), 1, "{name}");
            assert_eq!(el.child("ProfileToken").unwrap().text, "p&q", "{name}: token escaped and read back");
        }
        let el = op(&goto_preset("p", "3", None), "GotoPreset");
        assert_eq!(el.child("PresetToken").unwrap().text, "3");
        let el = op(&set_preset("p", "gate <1>"), "SetPreset");
        assert_eq!(el.child("PresetName").unwrap().text, "gate <1>");
        assert!(get_profiles().body.starts_with(&format!("<trt:GetProfiles xmlns:trt=\"{MEDIA_NS}\"")));
        assert_eq!(get_capabilities().action, format!("{DEVICE_NS}/GetCapabilities"));
    }

    #[test]
    fn status_reads_position_and_move_status_in_any_prefix() {
        let doc = r#"<tptz:GetStatusResponse xmlns:tptz="http://www.onvif.org/ver20/ptz/wsdl" xmlns:tt="http://www.onvif.org/ver10/schema">
<tptz:PTZStatus><tt:Position><tt:PanTilt x="0.25" y="-1" space="x"/><tt:Zoom x="0.5"/></tt:Position>
<tt:MoveStatus><tt:PanTilt>MOVING</tt:PanTilt><tt:Zoom>IDLE</tt:Zoom></tt:MoveStatus><tt:UtcTime>2024-01-01T00:00:00Z</tt:UtcTime>
</tptz:PTZStatus></tptz:GetStatusResponse>"#;
        let s = status(&parse(doc).unwrap()).unwrap();
        assert_eq!(s.position, Generic { pan: 0.25, tilt: -1.0, zoom: 0.5 });
        assert_eq!((s.pan_tilt, s.zoom), (MoveState::Moving, MoveState::Idle));
        assert_eq!(s.utc_time.as_deref(), Some("2024-01-01T00:00:00Z"));
        // ipycam's answer: undeclared `ptz:` prefix, MoveStatus an unfilled placeholder.
        let ipy = r#"<ptz:GetStatusResponse><ptz:PTZStatus><tt:Position><tt:PanTilt x="0.1" y="0.2"/><tt:Zoom x="0.0"/></tt:Position>
<tt:MoveStatus><tt:PanTilt>{{pan_tilt_status}}</tt:PanTilt><tt:Zoom>{{zoom_status}}</tt:Zoom></tt:MoveStatus></ptz:PTZStatus></ptz:GetStatusResponse>"#;
        let s = status(&parse(ipy).unwrap()).unwrap();
        assert_eq!((s.pan_tilt, s.zoom), (MoveState::Unknown, MoveState::Unknown));
        let bare = "<r><PTZStatus><Position><PanTilt x='0' y='0'/><Zoom x='1'/></Position><MoveStatus>IDLE</MoveStatus></PTZStatus></r>";
        assert_eq!(status(&parse(bare).unwrap()).unwrap().zoom, MoveState::Idle);
        let no_pos = "<r><PTZStatus><MoveStatus>IDLE</MoveStatus></PTZStatus></r>";
        assert!(status(&parse(no_pos).unwrap()).unwrap_err().contains("Position"));
        let nan = "<r><PTZStatus><Position><PanTilt x='NaN' y='0'/><Zoom x='1'/></Position></PTZStatus></r>";
        assert!(status(&parse(nan).unwrap()).is_err());
    }

    #[test]
    fn configuration_reads_the_schema_spelling_and_limits() {
        let doc = r#"<tptz:GetConfigurationsResponse><tptz:PTZConfiguration token="C1">
<tt:DefaultAbsolutePantTiltPositionSpace>http://www.onvif.org/ver10/tptz/PanTiltSpaces/PositionGenericSpace</tt:DefaultAbsolutePantTiltPositionSpace>
<tt:DefaultAbsoluteZoomPositionSpace>http://www.onvif.org/ver10/tptz/ZoomSpaces/PositionGenericSpace</tt:DefaultAbsoluteZoomPositionSpace>
<tt:PanTiltLimits><tt:Range><tt:URI>u</tt:URI><tt:XRange><tt:Min>-1.0</tt:Min><tt:Max>1.0</tt:Max></tt:XRange>
<tt:YRange><tt:Min>-0.5</tt:Min><tt:Max>1</tt:Max></tt:YRange></tt:Range></tt:PanTiltLimits>
<tt:ZoomLimits><tt:Range><tt:XRange><tt:Min>0</tt:Min><tt:Max>1</tt:Max></tt:XRange></tt:Range></tt:ZoomLimits>
</tptz:PTZConfiguration></tptz:GetConfigurationsResponse>"#;
        let c = &configurations(&parse(doc).unwrap())[0];
        assert_eq!(c.token, "C1");
        assert_eq!(c.default_absolute_pan_tilt_space.as_deref(), Some(PAN_TILT_POSITION_GENERIC));
        assert_eq!(c.default_absolute_zoom_space.as_deref(), Some(ZOOM_POSITION_GENERIC));
        assert_eq!((c.pan_range, c.tilt_range, c.zoom_range), (Some((-1.0, 1.0)), Some((-0.5, 1.0)), Some((0.0, 1.0))));
    }

    #[test]
    fn services_profiles_presets_and_clock() {
        let services = r#"<tds:GetServicesResponse><tds:Service><tds:Namespace>http://www.onvif.org/ver10/media/wsdl</tds:Namespace>
<tds:XAddr> http://c/media </tds:XAddr></tds:Service><tds:Service><tds:Namespace>http://www.onvif.org/ver20/ptz/wsdl</tds:Namespace>
<tds:XAddr>http://c/ptz</tds:XAddr></tds:Service></tds:GetServicesResponse>"#;
        assert_eq!(service_urls(&parse(services).unwrap()), ServiceUrls { media: Some("http://c/media".into()), ptz: Some("http://c/ptz".into()) });
        let caps = "<r><Capabilities><Media><XAddr>http://m</XAddr></Media><PTZ><XAddr>http://p</XAddr></PTZ></Capabilities></r>";
        assert_eq!(service_urls(&parse(caps).unwrap()).ptz.as_deref(), Some("http://p"));
        let profs = "<r><Profiles token='A'><Name>no ptz</Name></Profiles><Profiles token='B'><Name>main</Name><PTZConfiguration token='C'/></Profiles></r>";
        let p = profiles(&parse(profs).unwrap());
        assert_eq!((p.len(), p[1].token.as_str(), p[0].ptz.is_none(), p[1].ptz.is_some()), (2, "B", true, true));
        let pre = "<r><Preset token='1'><Name>gate</Name><PTZPosition><PanTilt x='0.5' y='0'/><Zoom x='0.2'/></PTZPosition></Preset><Preset token='2'/></r>";
        let p = presets(&parse(pre).unwrap());
        assert_eq!(p[0].position, Some(Generic { pan: 0.5, tilt: 0.0, zoom: 0.2 }));
        assert_eq!((p[1].token.as_str(), p[1].position), ("2", None));
        let dt = "<r><SystemDateAndTime><UTCDateTime><Time><Hour>7</Hour><Minute>50</Minute><Second>45</Second></Time>
<Date><Year>2010</Year><Month>9</Month><Day>16</Day></Date></UTCDateTime></SystemDateAndTime></r>";
        assert_eq!(system_time(&parse(dt).unwrap()), Some(UNIX_EPOCH + Duration::from_secs(1_284_623_445)));
    }
}
