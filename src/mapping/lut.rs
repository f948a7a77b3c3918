//! The spatial-mapping lookup table: omni pixel → PTZ (pan, tilt) that centres it.
//!
//! The omni and PTZ cameras sit at different places, so the direction to an object cannot be
//! computed from the omni pixel alone without knowing its depth; the paper (and we) sidestep this by
//! calibrating a grid of omni pixels on the *ground* (where the objects are) against the PTZ pose
//! that centres each one, and interpolating bilinearly in between.
//!
//! # Grid
//! Grid point `(i, j)` sits at the continuous omni pixel position `(i·step, j·step)` (pixel `(x, y)`
//! covers `[x, x+1) × [y, y+1)`, so its centre is `(x + 0.5, y + 0.5)`). The grid spans the whole
//! image: `cols = ceil(width / step) + 1`, `rows = ceil(height / step) + 1`.
//!
//! # Invalid corners (the stated rule)
//! A grid point is *invalid* when the PTZ cannot see it or it is off the road area. For a pixel in a
//! cell whose corners are not all valid, the bilinear weights of the **valid corners are
//! renormalised** to sum to one, provided those corners carry at least [`MIN_VALID_WEIGHT`] of the
//! bilinear weight; otherwise the pixel is **unreachable**. So a pixel is served only when it is
//! closer (in the bilinear sense) to calibrated ground than to uncalibrated ground, and a single
//! valid corner serves just the quarter cell around it. Pan is interpolated on angles unwrapped
//! around the first valid corner, so a cell straddling ±180° does not swing through 0°.
//!
//! # File format (`lut/*.json`)
//! JSON, `"format": "hybridcam-lut"`, `"version": 1`, with the omni size, grid step, units
//! (`"degrees"`), the samples file it was built from, and `points`: row-major, `null` = invalid,
//! `[pan_deg, tilt_deg]` otherwise. An optional fitted zoom law rides along (see [`super::zoom`]).

use super::zoom::ZoomLaw;
use crate::geom::{angle_diff_deg, wrap_deg, Point2};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Format tag written to and required in every LUT file.
pub const LUT_FORMAT: &str = "hybridcam-lut";
/// The one LUT file version this build reads and writes.
pub const LUT_VERSION: u32 = 1;
/// Minimum share of bilinear weight the valid corners of a cell must carry for a pixel to be
/// reachable (see the module docs).
pub const MIN_VALID_WEIGHT: f64 = 0.25;

/// Errors of building, reading and writing lookup tables. Each names the file and the problem.
#[derive(Debug, Error)]
pub enum LutError {
    #[error("LUT file {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("LUT file {path}: not valid LUT JSON: {reason}")]
    Parse { path: PathBuf, reason: String },
    #[error("LUT file {path}: {reason}")]
    Invalid { path: PathBuf, reason: String },
    #[error("samples file {path}, line {line}: {reason}")]
    Samples { path: PathBuf, line: usize, reason: String },
    #[error("LUT geometry: {0}")]
    Geometry(String),
}

/// One calibration sample: the PTZ pose that centres omni pixel `(u, v)`, or `None` when the
/// installer could not centre it (not visible from the PTZ, off the road).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridSample {
    pub u_px: f64,
    pub v_px: f64,
    pub pose: Option<(f64, f64)>,
}

/// Size and spacing of a LUT grid over an omni image.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    pub omni_width: u32,
    pub omni_height: u32,
    pub grid_step_px: f64,
}

impl GridSpec {
    pub fn validate(&self) -> Result<(), String> {
        if self.omni_width == 0 || self.omni_height == 0 || self.omni_width > 20_000 || self.omni_height > 20_000 {
            return Err(format!("omni size {}x{} is not a plausible image size", self.omni_width, self.omni_height));
        }
        if !(self.grid_step_px.is_finite() && self.grid_step_px >= 1.0) {
            return Err(format!("grid_step_px {} must be a finite number ≥ 1", self.grid_step_px));
        }
        Ok(())
    }
    pub fn cols(&self) -> usize {
        (self.omni_width as f64 / self.grid_step_px).ceil() as usize + 1
    }
    pub fn rows(&self) -> usize {
        (self.omni_height as f64 / self.grid_step_px).ceil() as usize + 1
    }
    /// Omni position of grid point `(i, j)`.
    pub fn point(&self, i: usize, j: usize) -> Point2 {
        Point2::new(i as f64 * self.grid_step_px, j as f64 * self.grid_step_px)
    }
}

/// The result of looking a pixel up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Lookup {
    /// The pose that centres the pixel; `valid_corners` tells how many of the cell's four corners
    /// were calibrated (4 = plain bilinear).
    Reachable { pan_deg: f64, tilt_deg: f64, valid_corners: u8 },
    /// Outside the image, or no (or too little) calibrated ground around it.
    Unreachable,
}

/// A built lookup table.
#[derive(Debug, Clone, PartialEq)]
pub struct Lut {
    spec: GridSpec,
    /// Row-major; NaN pan marks an invalid point (kept flat for a cache-friendly lookup).
    pan: Vec<f64>,
    tilt: Vec<f64>,
    source: String,
    zoom_law: Option<ZoomLaw>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct LutFileRepr {
    format: String,
    version: u32,
    #[serde(flatten)]
    spec: GridSpec,
    units: String,
    cols: usize,
    rows: usize,
    source_samples: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    zoom_law: Option<ZoomLaw>,
    points: Vec<Option<[f64; 2]>>,
}

impl Lut {
    /// Builds the table from grid samples. Every sample must lie on a grid point; grid points
    /// without a sample are invalid. `source` is recorded in the file (e.g. the samples path).
    pub fn build(spec: GridSpec, samples: &[GridSample], source: &str) -> Result<Self, LutError> {
        spec.validate().map_err(LutError::Geometry)?;
        let (cols, rows) = (spec.cols(), spec.rows());
        let mut pan = vec![f64::NAN; cols * rows];
        let mut tilt = vec![f64::NAN; cols * rows];
        let mut seen = vec![false; cols * rows];
        for s in samples {
            let fi = s.u_px / spec.grid_step_px;
            let fj = s.v_px / spec.grid_step_px;
            let (i, j) = (fi.round(), fj.round());
            if (fi - i).abs() > 1e-6 || (fj - j).abs() > 1e-6 || i < 0.0 || j < 0.0 || i as usize >= cols || j as usize >= rows {
                return Err(LutError::Geometry(format!(
                    "sample at ({}, {}) px is not on the {} px grid of a {}x{} image",
                    s.u_px, s.v_px, spec.grid_step_px, spec.omni_width, spec.omni_height
                )));
            }
            let k = j as usize * cols + i as usize;
            if seen[k] {
                return Err(LutError::Geometry(format!("two samples for grid point ({}, {}) px", s.u_px, s.v_px)));
            }
            seen[k] = true;
            if let Some((p, t)) = s.pose {
                if !(p.is_finite() && t.is_finite() && (-90.0..=90.0).contains(&t)) {
                    return Err(LutError::Geometry(format!("sample at ({}, {}) px has pan {p}, tilt {t}", s.u_px, s.v_px)));
                }
                pan[k] = wrap_deg(p);
                tilt[k] = t;
            }
        }
        Ok(Self { spec, pan, tilt, source: source.to_string(), zoom_law: None })
    }

    pub fn spec(&self) -> &GridSpec {
        &self.spec
    }
    pub fn source(&self) -> &str {
        &self.source
    }
    pub fn zoom_law(&self) -> Option<&ZoomLaw> {
        self.zoom_law.as_ref()
    }
    pub fn set_zoom_law(&mut self, law: Option<ZoomLaw>) {
        self.zoom_law = law;
    }
    /// Number of valid grid points and of all grid points.
    pub fn valid_points(&self) -> (usize, usize) {
        (self.pan.iter().filter(|p| !p.is_nan()).count(), self.pan.len())
    }
    /// The calibrated pose of grid point `(i, j)`, if valid.
    pub fn grid_pose(&self, i: usize, j: usize) -> Option<(f64, f64)> {
        let k = j * self.spec.cols() + i;
        (i < self.spec.cols() && j < self.spec.rows() && !self.pan[k].is_nan()).then(|| (self.pan[k], self.tilt[k]))
    }

    /// Pan/tilt for an omni position (continuous pixel coordinates), by the rule in the module docs.
    pub fn lookup(&self, p: Point2) -> Lookup {
        let (w, h) = (self.spec.omni_width as f64, self.spec.omni_height as f64);
        if !(p.x >= 0.0 && p.y >= 0.0 && p.x <= w && p.y <= h) {
            return Lookup::Unreachable;
        }
        let cols = self.spec.cols();
        let fx = p.x / self.spec.grid_step_px;
        let fy = p.y / self.spec.grid_step_px;
        let i = (fx.floor() as usize).min(cols - 2);
        let j = (fy.floor() as usize).min(self.spec.rows() - 2);
        let (tx, ty) = (fx - i as f64, fy - j as f64);
        let corners = [(i, j, (1.0 - tx) * (1.0 - ty)), (i + 1, j, tx * (1.0 - ty)), (i, j + 1, (1.0 - tx) * ty), (i + 1, j + 1, tx * ty)];
        let mut wsum = 0.0;
        let mut pan_ref = f64::NAN;
        let (mut pan_acc, mut tilt_acc) = (0.0, 0.0);
        let mut valid = 0u8;
        for (ci, cj, wgt) in corners {
            let k = cj * cols + ci;
            let pan = self.pan[k];
            if pan.is_nan() {
                continue;
            }
            if pan_ref.is_nan() {
                pan_ref = pan;
            }
            valid += 1;
            wsum += wgt;
            pan_acc += wgt * (pan_ref + angle_diff_deg(pan, pan_ref));
            tilt_acc += wgt * self.tilt[k];
        }
        if valid == 0 || wsum < MIN_VALID_WEIGHT - 1e-12 {
            return Lookup::Unreachable;
        }
        Lookup::Reachable { pan_deg: wrap_deg(pan_acc / wsum), tilt_deg: tilt_acc / wsum, valid_corners: valid }
    }

    /// Serialises to the versioned JSON format.
    pub fn to_json(&self) -> String {
        let repr = LutFileRepr {
            format: LUT_FORMAT.into(),
            version: LUT_VERSION,
            spec: self.spec,
            units: "degrees".into(),
            cols: self.spec.cols(),
            rows: self.spec.rows(),
            source_samples: self.source.clone(),
            zoom_law: self.zoom_law,
            points: self.pan.iter().zip(&self.tilt).map(|(&p, &t)| (!p.is_nan()).then_some([p, t])).collect(),
        };
        // Serialising plain numbers and strings cannot fail.
        serde_json::to_string(&repr).unwrap_or_default()
    }

    /// Parses and fully checks a LUT file's text; `path` is only used in errors.
    pub fn from_json(path: &Path, text: &str) -> Result<Self, LutError> {
        let invalid = |reason: String| LutError::Invalid { path: path.to_path_buf(), reason };
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| LutError::Parse { path: path.to_path_buf(), reason: e.to_string() })?;
        match value.get("format").and_then(|f| f.as_str()) {
            Some(LUT_FORMAT) => {}
            Some(other) => return Err(invalid(format!("format is {other:?}, expected {LUT_FORMAT:?}"))),
            None => return Err(invalid(format!("no \"format\": {LUT_FORMAT:?} field (not a hybridcam LUT?)"))),
        }
        match value.get("version").and_then(|v| v.as_u64()) {
            Some(v) if v == LUT_VERSION as u64 => {}
            Some(v) => return Err(invalid(format!("version {v} is not supported (this build reads version {LUT_VERSION})"))),
            None => return Err(invalid("no numeric \"version\" field".into())),
        }
        let repr: LutFileRepr =
            serde_json::from_value(value).map_err(|e| LutError::Parse { path: path.to_path_buf(), reason: e.to_string() })?;
        repr.spec.validate().map_err(invalid)?;
        if repr.units != "degrees" {
            return Err(invalid(format!("units are {:?}, expected \"degrees\"", repr.units)));
        }
        let (cols, rows) = (repr.spec.cols(), repr.spec.rows());
        if repr.cols != cols || repr.rows != rows {
            return Err(invalid(format!(
                "grid is {}x{} but a {}x{} image with step {} needs {cols}x{rows}",
                repr.cols, repr.rows, repr.spec.omni_width, repr.spec.omni_height, repr.spec.grid_step_px
            )));
        }
        if repr.points.len() != cols * rows {
            return Err(invalid(format!("{} points for a {cols}x{rows} grid (expected {})", repr.points.len(), cols * rows)));
        }
        let mut pan = Vec::with_capacity(repr.points.len());
        let mut tilt = Vec::with_capacity(repr.points.len());
        for (k, pt) in repr.points.iter().enumerate() {
            match pt {
                None => {
                    pan.push(f64::NAN);
                    tilt.push(f64::NAN);
                }
                Some([p, t]) => {
                    if !(p.is_finite() && t.is_finite() && (-90.0..=90.0).contains(t)) {
                        return Err(invalid(format!("point {} (column {}, row {}) has pan {p}, tilt {t}", k, k % cols, k / cols)));
                    }
                    pan.push(wrap_deg(*p));
                    tilt.push(*t);
                }
            }
        }
        if let Some(law) = &repr.zoom_law {
            law.validate().map_err(|e| invalid(format!("zoom_law: {e}")))?;
        }
        Ok(Self { spec: repr.spec, pan, tilt, source: repr.source_samples, zoom_law: repr.zoom_law })
    }

    pub fn load(path: &Path) -> Result<Self, LutError> {
        let text = std::fs::read_to_string(path).map_err(|source| LutError::Io { path: path.to_path_buf(), source })?;
        Self::from_json(path, &text)
    }

    pub fn save(&self, path: &Path) -> Result<(), LutError> {
        std::fs::write(path, self.to_json()).map_err(|source| LutError::Io { path: path.to_path_buf(), source })
    }
}

/// Header and column names of the grid-samples CSV.
pub const SAMPLES_HEADER: &str = "u_px,v_px,valid,pan_deg,tilt_deg";

/// Writes grid samples as CSV: `# omni_width=… omni_height=… grid_step_px=…` then
/// [`SAMPLES_HEADER`] and one line per grid point (`valid` 1/0; pan/tilt empty when invalid).
pub fn samples_to_csv(spec: &GridSpec, samples: &[GridSample]) -> String {
    let mut out = format!(
        "# omni_width={} omni_height={} grid_step_px={}\n{SAMPLES_HEADER}\n",
        spec.omni_width, spec.omni_height, spec.grid_step_px
    );
    for s in samples {
        match s.pose {
            Some((p, t)) => {
                let _ = writeln!(out, "{},{},1,{:.6},{:.6}", s.u_px, s.v_px, p, t);
            }
            None => {
                let _ = writeln!(out, "{},{},0,,", s.u_px, s.v_px);
            }
        }
    }
    out
}

/// Parses a grid-samples CSV (see [`samples_to_csv`]); errors name the line and the column.
pub fn samples_from_csv(path: &Path, text: &str) -> Result<(GridSpec, Vec<GridSample>), LutError> {
    let err = |line: usize, reason: String| LutError::Samples { path: path.to_path_buf(), line, reason };
    let mut lines = text.lines().enumerate().map(|(n, l)| (n + 1, l.trim()));
    let (n, meta) = lines.next().ok_or_else(|| err(1, "empty file".into()))?;
    let meta = meta.strip_prefix('#').ok_or_else(|| err(n, "first line must be `# omni_width=W omni_height=H grid_step_px=S`".into()))?;
    let (mut w, mut h, mut step) = (None, None, None);
    for kv in meta.split_whitespace() {
        let (k, v) = kv.split_once('=').ok_or_else(|| err(n, format!("metadata item {kv:?} is not key=value")))?;
        let bad = || err(n, format!("metadata {k}: {v:?} is not a number"));
        match k {
            "omni_width" => w = Some(v.parse::<u32>().map_err(|_| bad())?),
            "omni_height" => h = Some(v.parse::<u32>().map_err(|_| bad())?),
            "grid_step_px" => step = Some(v.parse::<f64>().map_err(|_| bad())?),
            _ => return Err(err(n, format!("unknown metadata key {k:?}"))),
        }
    }
    let spec = GridSpec {
        omni_width: w.ok_or_else(|| err(n, "metadata lacks omni_width".into()))?,
        omni_height: h.ok_or_else(|| err(n, "metadata lacks omni_height".into()))?,
        grid_step_px: step.ok_or_else(|| err(n, "metadata lacks grid_step_px".into()))?,
    };
    spec.validate().map_err(|r| err(n, r))?;
    let (n, header) = lines.next().ok_or_else(|| err(2, format!("missing header line {SAMPLES_HEADER:?}")))?;
    if header != SAMPLES_HEADER {
        return Err(err(n, format!("header is {header:?}, expected {SAMPLES_HEADER:?}")));
    }
    let mut samples = Vec::new();
    for (n, line) in lines {
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let cols: Vec<&str> = line.split(',').collect();
        if cols.len() != 5 {
            return Err(err(n, format!("{} columns, expected 5 ({SAMPLES_HEADER})", cols.len())));
        }
        let num = |i: usize, name: &str| -> Result<f64, LutError> {
            cols[i].trim().parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| err(n, format!("{name}: {:?} is not a finite number", cols[i])))
        };
        let (u, v) = (num(0, "u_px")?, num(1, "v_px")?);
        let pose = match cols[2].trim() {
            "1" => Some((num(3, "pan_deg")?, num(4, "tilt_deg")?)),
            "0" => None,
            other => return Err(err(n, format!("valid: {other:?} must be 1 or 0"))),
        };
        samples.push(GridSample { u_px: u, v_px: v, pose });
    }
    Ok((spec, samples))
}

pub fn read_samples(path: &Path) -> Result<(GridSpec, Vec<GridSample>), LutError> {
    let text = std::fs::read_to_string(path).map_err(|source| LutError::Io { path: path.to_path_buf(), source })?;
    samples_from_csv(path, &text)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> GridSpec {
        GridSpec { omni_width: 48, omni_height: 24, grid_step_px: 24.0 }
    }

    /// A LUT whose pan = x/10 − 1, tilt = −y/10: bilinear must reproduce a linear field exactly.
    fn linear_lut(invalid: &[(usize, usize)]) -> Lut {
        let s = spec();
        let mut samples = Vec::new();
        for j in 0..s.rows() {
            for i in 0..s.cols() {
                let p = s.point(i, j);
                let pose = (!invalid.contains(&(i, j))).then(|| (p.x / 10.0 - 1.0, -p.y / 10.0));
                samples.push(GridSample { u_px: p.x, v_px: p.y, pose });
            }
        }
        Lut::build(s, &samples, "test").unwrap()
    }

    fn reach(l: Lookup) -> (f64, f64, u8) {
        match l {
            Lookup::Reachable { pan_deg, tilt_deg, valid_corners } => (pan_deg, tilt_deg, valid_corners),
            Lookup::Unreachable => panic!("unreachable"),
        }
    }

    #[test]
    fn bilinear_reproduces_a_linear_field() {
        let lut = linear_lut(&[]);
        for &(x, y) in &[(0.0, 0.0), (10.5, 3.25), (47.9, 23.9), (48.0, 24.0), (24.0, 12.0)] {
            let (p, t, v) = reach(lut.lookup(Point2::new(x, y)));
            assert!((p - (x / 10.0 - 1.0)).abs() < 1e-9 && (t + y / 10.0).abs() < 1e-9, "{x},{y}: {p},{t}");
            assert_eq!(v, 4);
        }
        assert_eq!(lut.lookup(Point2::new(-0.1, 3.0)), Lookup::Unreachable);
        assert_eq!(lut.lookup(Point2::new(3.0, 24.5)), Lookup::Unreachable);
        assert_eq!(lut.lookup(Point2::new(f64::NAN, 3.0)), Lookup::Unreachable);
    }

    #[test]
    fn invalid_corners_renormalise_or_become_unreachable() {
        // Cell (0,0): corner (1,1) invalid → three valid corners.
        let lut = linear_lut(&[(1, 1)]);
        let (_, _, v) = reach(lut.lookup(Point2::new(2.0, 2.0)));
        assert_eq!(v, 3);
        // Three valid corners always carry ≥ 3/4 of the weight, so such cells are fully served;
        // the threshold matters when only one corner is valid.
        let lone = linear_lut(&[(1, 0), (0, 1), (1, 1)]);
        let (p, t, v) = reach(lone.lookup(Point2::new(3.0, 3.0)));
        assert_eq!(v, 1);
        assert!((p - -1.0).abs() < 1e-9 && t.abs() < 1e-9, "a lone valid corner gives its own pose");
        // (1−tx)(1−ty) < 0.25 far from the lone corner → unreachable.
        assert_eq!(lone.lookup(Point2::new(20.0, 20.0)), Lookup::Unreachable);
        let none = linear_lut(&[(0, 0), (1, 0), (0, 1), (1, 1)]);
        assert_eq!(none.lookup(Point2::new(5.0, 5.0)), Lookup::Unreachable);
    }

    #[test]
    fn pan_interpolates_across_the_wrap_without_swinging_through_zero() {
        let s = GridSpec { omni_width: 24, omni_height: 24, grid_step_px: 24.0 };
        let samples = vec![
            GridSample { u_px: 0.0, v_px: 0.0, pose: Some((179.0, 0.0)) },
            GridSample { u_px: 24.0, v_px: 0.0, pose: Some((-179.0, 0.0)) },
            GridSample { u_px: 0.0, v_px: 24.0, pose: Some((179.0, 0.0)) },
            GridSample { u_px: 24.0, v_px: 24.0, pose: Some((-179.0, 0.0)) },
        ];
        let lut = Lut::build(s, &samples, "wrap").unwrap();
        let (p, _, _) = reach(lut.lookup(Point2::new(12.0, 12.0)));
        assert!((p.abs() - 180.0).abs() < 1e-9, "midpoint of 179 and -179 is 180, got {p}");
        let (p, _, _) = reach(lut.lookup(Point2::new(18.0, 12.0)));
        assert!((p - -179.5).abs() < 1e-9, "got {p}");
    }

    #[test]
    fn json_round_trip_and_bad_files_name_the_problem() {
        let mut lut = linear_lut(&[(2, 1)]);
        lut.set_zoom_law(Some(ZoomLaw::paper_default()));
        let path = Path::new("lut/test.json");
        let back = Lut::from_json(path, &lut.to_json()).unwrap();
        assert_eq!(back.valid_points(), lut.valid_points());
        assert_eq!(back.lookup(Point2::new(7.0, 9.0)), lut.lookup(Point2::new(7.0, 9.0)));
        assert_eq!(back.zoom_law(), lut.zoom_law());

        let text = lut.to_json();
        let cases = [
            (text.replace("\"version\":1", "\"version\":7"), "version 7"),
            (text.replace("hybridcam-lut", "other"), "format"),
            (text.replace("\"omni_width\":48", "\"omni_width\":72"), "needs"),
            (text.replace("[-1.0,-0.0]", "[-1.0,-0.0],null"), "points"),
            ("{not json".to_string(), "not valid LUT JSON"),
        ];
        for (bad, want) in cases {
            let e = Lut::from_json(path, &bad).unwrap_err().to_string();
            assert!(e.contains("lut/test.json") && e.contains(want), "{want}: {e}");
        }
        // NaN cannot be written as JSON; a huge tilt stands in for a corrupt number.
        let e = Lut::from_json(path, &text.replacen("-0.0]", "-1e300]", 1)).unwrap_err().to_string();
        assert!(e.contains("tilt"), "{e}");
    }

    #[test]
    fn samples_csv_round_trip_and_errors() {
        let s = spec();
        let samples = vec![
            GridSample { u_px: 0.0, v_px: 0.0, pose: Some((1.5, -20.0)) },
            GridSample { u_px: 24.0, v_px: 0.0, pose: None },
        ];
        let text = samples_to_csv(&s, &samples);
        let path = Path::new("calib/s.csv");
        let (s2, back) = samples_from_csv(path, &text).unwrap();
        assert_eq!((s2, back), (s, samples));
        let missing = text.replace("0,0,1,1.500000,-20.000000", "0,0,1,1.5");
        let e = samples_from_csv(path, &missing).unwrap_err().to_string();
        assert!(e.contains("calib/s.csv") && e.contains("line 3") && e.contains("columns"), "{e}");
        let e = samples_from_csv(path, "u_px,v_px\n").unwrap_err().to_string();
        assert!(e.contains("line 1"), "{e}");
        let e = Lut::build(s, &[GridSample { u_px: 5.0, v_px: 0.0, pose: None }], "x").unwrap_err().to_string();
        assert!(e.contains("not on the 24 px grid"), "{e}");
    }
}
