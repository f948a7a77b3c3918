//! Zoom-law calibration (`hybridcam calib zoom`): samples of (omni bbox area, zoom that frames the
//! object) from simulated road users of one known class, and the fit of [`ZoomLaw`].
//!
//! Per sample: an object of the class fully visible in the omni view; the PTZ is pointed at its
//! middle at 1x and the object's height in the PTZ image is measured (the simulator's PTZ box of
//! that render — on site, the installer reads it off the frame); the zoom that makes it fill
//! `fill` of the frame height is `fill·H / h` (the image height scales linearly with zoom).
//! Each object is sampled at most every `min_gap_s`, so one slow pedestrian does not fill the set.

use super::CalibError;
use crate::class::ObjectClass;
use crate::driver::PtzPose;
use crate::image::BgrImage;
use crate::mapping::zoom::{ZoomLaw, ZoomSample};
use crate::sim::Simulator;
use nalgebra::Vector3;
use std::collections::HashMap;
use std::fmt::Write as _;

/// Settings of a zoom calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZoomCalibParams {
    pub class: ObjectClass,
    /// Fraction of the PTZ frame height the object should fill.
    pub fill: f64,
    pub samples: usize,
    /// Give up after this much simulated time.
    pub max_seconds: f64,
    pub min_gap_s: f64,
    /// Least visible fraction (omni and PTZ) of a sampled object.
    pub min_visible: f64,
}

impl Default for ZoomCalibParams {
    fn default() -> Self {
        Self { class: ObjectClass::Car, fill: 0.6, samples: 150, max_seconds: 300.0, min_gap_s: 0.4, min_visible: 0.95 }
    }
}

/// Collects zoom samples (module docs).
pub fn collect_zoom_samples(sim: &mut Simulator, p: &ZoomCalibParams, mut progress: impl FnMut(usize, usize)) -> Result<Vec<ZoomSample>, CalibError> {
    if !(p.fill > 0.0 && p.fill <= 1.0) {
        return Err(CalibError::Param { name: "fill", reason: format!("{} must be in (0, 1]", p.fill) });
    }
    let (w, h) = (sim.scenario().ptz.width as f64, sim.scenario().ptz.height as f64);
    let mut omni = BgrImage::new(0, 0);
    let mut ptz = BgrImage::new(0, 0);
    let mut last: HashMap<u32, f64> = HashMap::new();
    let mut out = Vec::new();
    let t_end = sim.time_s() + p.max_seconds;
    while out.len() < p.samples && sim.time_s() < t_end {
        sim.render_omni(&mut omni);
        let truth = sim.truth();
        let t = sim.time_s();
        let candidates: Vec<_> = truth
            .objects
            .iter()
            .filter(|o| o.class == p.class && o.visible_fraction >= p.min_visible && o.omni_bbox.is_some())
            .filter(|o| last.get(&o.id).is_none_or(|&tl| t - tl >= p.min_gap_s))
            .cloned()
            .collect();
        for o in candidates {
            let Some(obox) = o.omni_bbox else { continue };
            let mid = Vector3::new(o.world[0], o.world[1], o.size_m[2] / 2.0);
            let (pan, tilt) = sim.ptz_rig().aim(&mid);
            let pose = PtzPose::new(pan, tilt, 1.0);
            sim.render_ptz(pose, pose, &mut ptz);
            let Some(seen) = sim.truth().objects.into_iter().find(|q| q.id == o.id) else { continue };
            let Some(pbox) = seen.ptz_bbox else { continue };
            let clipped = pbox.x <= 0.0 || pbox.y <= 0.0 || pbox.right() >= w || pbox.bottom() >= h;
            if clipped || seen.ptz_visible_fraction < p.min_visible || pbox.h < 2.0 {
                continue;
            }
            last.insert(o.id, t);
            out.push(ZoomSample { area_px2: obox.area(), zoom: p.fill * h / pbox.h });
            progress(out.len(), p.samples);
        }
        sim.step();
    }
    Ok(out)
}

/// Fits the zoom law to samples and reports its RMS log error. `max_zoom` is fitted too, in
/// 0.5x steps up to the camera's `camera_max_zoom`: on a site where even the farthest object needs
/// less than the lens's full zoom, pinning the plateau at the lens maximum (the paper's 24x) would
/// over-zoom every far object.
pub fn fit_zoom(samples: &[ZoomSample], camera_max_zoom: f64) -> Result<(ZoomLaw, f64), CalibError> {
    let mut best: Option<(ZoomLaw, f64)> = None;
    let steps = ((camera_max_zoom - 1.0) / 0.5).floor().max(0.0) as usize;
    for k in 0..=steps {
        let mz = (1.0 + 0.5 * k as f64).min(camera_max_zoom);
        let Ok(law) = ZoomLaw::fit(samples, mz) else { continue };
        let e = rms_log_error_vs_camera(&law, samples, camera_max_zoom);
        if best.is_none_or(|(_, b)| e < b) {
            best = Some((law, e));
        }
    }
    match best {
        Some(b) => Ok(b),
        None => Ok((ZoomLaw::fit(samples, camera_max_zoom)?, f64::NAN)),
    }
}

/// RMS log-zoom error against the sample zooms clamped to the *camera's* range (not the law's
/// plateau, which [`ZoomLaw::rms_log_error`] clamps to and so cannot compare plateaus).
pub fn rms_log_error_vs_camera(law: &ZoomLaw, samples: &[ZoomSample], camera_max_zoom: f64) -> f64 {
    let n = samples.len().max(1) as f64;
    (samples.iter().map(|s| (law.zoom(s.area_px2).ln() - s.zoom.clamp(1.0, camera_max_zoom).ln()).powi(2)).sum::<f64>() / n).sqrt()
}

/// Zoom samples as CSV (`area_px2,zoom`).
pub fn zoom_samples_csv(samples: &[ZoomSample]) -> String {
    let mut s = String::from("area_px2,zoom\n");
    for z in samples {
        let _ = writeln!(s, "{:.1},{:.4}", z.area_px2, z.zoom);
    }
    s
}
