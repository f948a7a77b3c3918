//! Labelled omni samples from simulated traffic (`hybridcam dataset`).
//!
//! Samples are the omni loop's own blobs (ABL → clean-up → blobs, the same code and settings as
//! classification), labelled by matching each blob to the ground-truth box of one object: a blob
//! counts when it overlaps exactly one sufficiently visible object inside the classification
//! region with IoU ≥ `min_iou` and no other object's box touches it. Blobs of merged or occluded
//! objects are left out, because their shape describes no single class.

use super::{frames_for, omni_config_for, LockstepError};
use crate::class::ObjectClass;
use crate::classify::dataset::OmniSample;
use crate::classify::features::{shape_features, HwMode};
use crate::image::{BgrImage, GrayImage};
use crate::omni::abl::{Abl, AblParams};
use crate::omni::blobs::BlobExtractor;
use crate::omni::pipeline::OmniConfig;
use crate::sim::scenario::Scenario;
use crate::sim::Simulator;
use serde::Serialize;

/// What counts as a clean sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExtractParams {
    /// Only objects with |θ| ≤ this (the classification region), degrees.
    pub region_half_deg: f64,
    /// Only objects at least this visible (0..1).
    pub min_visible_fraction: f64,
    /// Blob ↔ object IoU needed.
    pub min_iou: f64,
    /// Frames at the start left out while the background model settles, seconds.
    pub warmup_s: f64,
    /// Keep every n-th frame of an object (1 = all), to thin out near-duplicate samples.
    pub frame_stride: u64,
    /// Background model instead of the site configuration's (a model must be trained on the
    /// blobs of the background model it will run with).
    pub abl: Option<AblParams>,
}

impl Default for ExtractParams {
    fn default() -> Self {
        Self { region_half_deg: 30.0, min_visible_fraction: 0.95, min_iou: 0.5, warmup_s: 2.0, frame_stride: 1, abl: None }
    }
}

/// Per-class object and sample counts of an extraction.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ExtractSummary {
    pub seed: u64,
    pub frames: u64,
    pub samples: u64,
    /// Distinct objects with at least one sample, by class in table order.
    pub objects: [u64; 4],
    pub samples_per_class: [u64; 4],
}

/// Runs `seconds` of `scenario` and returns its labelled samples. `omni` overrides the omni loop
/// settings (default: [`omni_config_for`] the site).
pub fn extract_omni_samples(
    scenario: Scenario,
    seconds: f64,
    omni: Option<OmniConfig>,
    params: &ExtractParams,
    mut progress: impl FnMut(u64, u64),
) -> Result<(Vec<OmniSample>, ExtractSummary), LockstepError> {
    let seed = scenario.seed;
    let mut sim = Simulator::new(scenario)?;
    let frames = frames_for(&sim, seconds)?;
    let cfg = omni.unwrap_or_else(|| omni_config_for(&sim));
    let mut abl = Abl::new(params.abl.unwrap_or(cfg.abl))?;
    let mut blobs = BlobExtractor::new(cfg.cleanup)?;
    let (w, h) = (sim.scenario().omni.width as usize, sim.scenario().omni.height as usize);
    let mut frame = BgrImage::new(w, h);
    let mut gray = GrayImage::new(w, h);
    let mut mask = GrayImage::new(w, h);
    let warmup = (params.warmup_s * sim.fps()).round() as u64;
    let stride = params.frame_stride.max(1);
    let mut samples = Vec::new();
    let mut summary = ExtractSummary { seed, frames, ..Default::default() };
    let mut seen_objects = std::collections::BTreeSet::new();
    let mut last_kept: std::collections::HashMap<u32, u64> = std::collections::HashMap::new();
    for i in 0..frames {
        sim.render_omni(&mut frame);
        abl.apply_frame(&frame, &mut gray, &mut mask)?;
        let found = blobs.extract(&mask)?;
        let truth = sim.truth();
        if i >= warmup {
            for o in &truth.objects {
                let (Some(gt), Some(theta)) = (o.omni_bbox, o.omni_theta_deg) else { continue };
                if theta.abs() > params.region_half_deg || o.visible_fraction < params.min_visible_fraction {
                    continue;
                }
                let Some((bi, iou)) = found.iter().enumerate().map(|(k, b)| (k, b.bbox.iou(&gt))).max_by(|a, b| a.1.total_cmp(&b.1)) else { continue };
                if iou < params.min_iou {
                    continue;
                }
                let blob = &found[bi];
                let touches_other = truth.objects.iter().any(|p| p.id != o.id && p.omni_bbox.is_some_and(|r| r.intersection_area(&blob.bbox) > 0.0));
                if touches_other {
                    continue;
                }
                if last_kept.get(&o.id).is_some_and(|&f| i - f < stride) {
                    continue;
                }
                last_kept.insert(o.id, i);
                let img = shape_features(blob, cfg.center, HwMode::ImageAxes);
                let rad = shape_features(blob, cfg.center, HwMode::Radial);
                samples.push(OmniSample {
                    class: o.class,
                    seed,
                    object_id: o.id as u64,
                    frame: i,
                    theta_deg: theta,
                    area: img.area,
                    elongation: img.elongation,
                    hw_image: img.hw,
                    hw_radial: rad.hw,
                    radius_px: img.radius,
                    bbox: blob.bbox,
                });
                summary.samples_per_class[o.class.index()] += 1;
                if seen_objects.insert(o.id) {
                    summary.objects[o.class.index()] += 1;
                }
            }
        }
        sim.step();
        progress(i + 1, frames);
    }
    summary.samples = samples.len() as u64;
    Ok((samples, summary))
}

/// Class names in table order, for printing summaries.
pub fn class_names() -> [&'static str; 4] {
    ObjectClass::ALL.map(|c| c.name())
}
