//! Side-view PTZ training crops from the simulated site (`hybridcam dataset-ptz`).
//!
//! Per episode, as the PTZ loop's classify job would: pick an object crossing the classification
//! region, point the PTZ (the rig's aim at the object's middle, ahead of it by `lead_s`) at the
//! zoom law's zoom times `zoom_factor`, hold still, and run [`PtzForeground`] on every frame; each
//! blob that matches a true PTZ box (IoU ≥ `min_iou`, 0.5 by default; the shipped models used 0.3,
//! training/README.md) is a sample labelled with that object's class. Crops are written as grey
//! PNGs (the box enlarged to its HOG window's aspect plus a margin for the augmentation, shrunk to
//! ≤ 240 px high) with `labels.csv` (`file,class,x,y,w,h` of the box inside the crop), so `train
//! svm` sees exactly the boxes the loop will classify.
//!
//! [`write_loop_dataset`] (`--from-loop`) takes the crops from the whole system running instead:
//! the blobs the live loop classified, merged and cut ones included (tried, not shipped:
//! training/README.md).

use super::hybrid_eval::{evaluate_hybrid_with, HybridEvalParams};
use super::LockstepError;
use crate::class::ObjectClass;
use crate::classify::hog::enlarge_to_aspect;
use crate::classify::knn::KnnModel;
use crate::classify::svm::{PtzClassifier, PtzRoute};
use crate::driver::PtzPose;
use crate::geom::Rect;
use crate::image::{BgrImage, GrayImage};
use crate::mapping::lut::Lut;
use crate::mapping::zoom::ZoomLaw;
use crate::ptz::foreground::{ForegroundParams, ForegroundResult, PtzForeground};
use crate::sim::scenario::Scenario;
use crate::sim::truth::FrameTruth;
use crate::sim::Simulator;
use nalgebra::Vector3;
use std::collections::HashSet;
use std::fmt::Write as _;
use std::path::Path;

/// Settings of a PTZ dataset run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PtzDatasetParams {
    pub seconds: f64,
    pub zoom_law: ZoomLaw,
    pub zoom_factor: f64,
    /// Aim this far ahead of the object (seconds of its motion).
    pub lead_s: f64,
    /// Frames held per episode.
    pub hold_frames: u32,
    /// Keep every n-th matched blob of an episode.
    pub stride: u32,
    pub foreground: ForegroundParams,
    /// Largest omni |θ| of an object to start an episode on (a side view).
    pub region_half_deg: f64,
    /// Least IoU of a blob with the object's true PTZ box to keep it.
    pub min_iou: f64,
}

impl Default for PtzDatasetParams {
    fn default() -> Self {
        Self {
            seconds: 120.0,
            zoom_law: ZoomLaw::paper_default(),
            zoom_factor: 0.35,
            lead_s: 0.6,
            hold_frames: 40,
            stride: 2,
            foreground: ForegroundParams::default(),
            region_half_deg: 30.0,
            min_iou: 0.5,
        }
    }
}

/// Counts per class written.
pub type ClassCounts = [usize; 4];

/// Writes crops and `labels.csv` into `out` (module docs); returns the counts per class.
pub fn write_ptz_dataset(scenario: Scenario, p: &PtzDatasetParams, out: &Path, mut progress: impl FnMut(f64, f64)) -> Result<ClassCounts, LockstepError> {
    std::fs::create_dir_all(out).map_err(|e| output_error(out, e))?;
    let mut sim = Simulator::new(scenario)?;
    let t_end = p.seconds;
    let (w, h) = (sim.scenario().ptz.width as f64, sim.scenario().ptz.height as f64);
    let mut omni = BgrImage::new(0, 0);
    let mut ptz = BgrImage::new(0, 0);
    let mut done: HashSet<u32> = HashSet::new();
    let mut sink = CropSink::new(out, format!("s{}", sim.scenario().seed));
    while sim.time_s() < t_end {
        sim.render_omni(&mut omni);
        let truth = sim.truth();
        let pick = truth.objects.iter().find(|o| {
            !done.contains(&o.id) && o.visible_fraction > 0.9 && o.omni_bbox.is_some() && o.omni_theta_deg.is_some_and(|t| t.abs() <= p.region_half_deg)
        });
        let Some(o) = pick.cloned() else {
            sim.step();
            progress(sim.time_s(), t_end);
            continue;
        };
        done.insert(o.id);
        let ahead = Vector3::new(o.world[0] + o.velocity[0] * p.lead_s, o.world[1] + o.velocity[1] * p.lead_s, o.size_m[2] / 2.0);
        let (pan, tilt) = sim.ptz_rig().aim(&ahead);
        let area = o.omni_bbox.map_or(0.0, |b| b.area());
        let zoom = (p.zoom_law.zoom(area) * p.zoom_factor).clamp(1.0, sim.scenario().ptz.zoom_max);
        let pose = PtzPose::new(pan, tilt, zoom);
        let mut fg = PtzForeground::new(p.foreground).map_err(|e| LockstepError::Invalid { what: "foreground", reason: e.to_string() })?;
        let mut matched = 0u32;
        for _ in 0..p.hold_frames {
            sim.render_ptz(pose, pose, &mut ptz);
            let r = fg.feed(&ptz, false).map_err(|e| LockstepError::Invalid { what: "foreground", reason: e.to_string() })?;
            if let ForegroundResult::Ready { blob: Some(b) } = r {
                if let Some(class) = sample_class(&sim.truth(), b.bbox, (w, h), p.min_iou) {
                    matched += 1;
                    if matched.is_multiple_of(p.stride) {
                        sink.write(&ptz.to_gray(), b.bbox, class)?;
                    }
                }
            }
            sim.step();
        }
        progress(sim.time_s(), t_end);
    }
    sink.finish()
}

/// The class a blob is a training sample of: that of the true PTZ box it overlaps most, when the
/// IoU is at least `min_iou`, the blob lies wholly inside the frame and the object is more than
/// 80 % visible.
fn sample_class(truth: &FrameTruth, b: Rect, (w, h): (f64, f64), min_iou: f64) -> Option<ObjectClass> {
    let (q, iou) = truth.objects.iter().filter_map(|q| q.ptz_bbox.map(|pb| (q, pb.iou(&b)))).max_by(|a, b| a.1.total_cmp(&b.1))?;
    let inside = b.x > 1.0 && b.y > 1.0 && b.right() < w - 1.0 && b.bottom() < h - 1.0;
    (iou >= min_iou && inside && q.ptz_visible_fraction > 0.8).then_some(q.class)
}

/// Crops written into one directory (`PREFIX_NNNNNN.png`) and their `labels.csv` rows.
struct CropSink<'a> {
    out: &'a Path,
    prefix: String,
    csv: String,
    counts: ClassCounts,
    n: usize,
}

impl<'a> CropSink<'a> {
    fn new(out: &'a Path, prefix: String) -> Self {
        Self { out, prefix, csv: String::from("file,class,x,y,w,h\n"), counts: [0; 4], n: 0 }
    }

    fn write(&mut self, gray: &GrayImage, bbox: Rect, class: ObjectClass) -> Result<(), LockstepError> {
        let name = format!("{}_{:06}.png", self.prefix, self.n);
        let (crop, local) = crop_for_training(gray, bbox, class);
        crate::video::write_gray(&self.out.join(&name), &crop).map_err(|e| LockstepError::Invalid { what: "crop", reason: e.to_string() })?;
        let _ = writeln!(self.csv, "{name},{},{:.1},{:.1},{:.1},{:.1}", class.name(), local.x, local.y, local.w, local.h);
        self.counts[class.index()] += 1;
        self.n += 1;
        Ok(())
    }

    /// Appends the rows to the directory's `labels.csv`; the counts per class written.
    fn finish(self) -> Result<ClassCounts, LockstepError> {
        append_labels(self.out, self.csv)?;
        Ok(self.counts)
    }
}

/// An I/O failure on a dataset file or directory, naming it.
fn output_error(path: &Path, e: std::io::Error) -> LockstepError {
    LockstepError::Invalid { what: "dataset-ptz output", reason: format!("{}: {e}", path.display()) }
}

/// Appends `csv` (with its header) to `out/labels.csv`, so several runs can fill one directory.
fn append_labels(out: &Path, csv: String) -> Result<(), LockstepError> {
    let labels = out.join("labels.csv");
    let mut existing = std::fs::read_to_string(&labels).unwrap_or_default();
    if existing.is_empty() {
        existing = csv;
    } else {
        existing.push_str(csv.split_once('\n').map_or("", |(_, rest)| rest));
    }
    std::fs::write(&labels, existing).map_err(|e| output_error(&labels, e))
}

/// The live loop's own blobs as training crops (`dataset-ptz --from-loop`): the whole system runs
/// as in `eval` ([`evaluate_hybrid_with`]) and every blob it classifies that matches a true PTZ
/// box (IoU ≥ `min_iou`, wholly inside the frame, the object ≥ 80 % visible) is a sample of that
/// object's class; every `stride`-th such blob of a track is kept. The episodes of
/// [`write_ptz_dataset`] see one object at a time; the loop also sees the blobs merged, cut by a
/// passing object or half-absorbed by the background that it will classify live. Which blobs the
/// loop classifies does not depend on the PTZ models' answers (a job ends on a vote count), so
/// the crops do not depend on the models the run used.
#[allow(clippy::too_many_arguments)]
pub fn write_loop_dataset(
    scenario: Scenario,
    knn: &KnnModel,
    lut: &Lut,
    models: &PtzClassifier,
    params: &HybridEvalParams,
    min_iou: f64,
    stride: u32,
    out: &Path,
    progress: impl FnMut(u64, u64),
) -> Result<ClassCounts, LockstepError> {
    if !(min_iou > 0.0 && min_iou <= 1.0) || stride == 0 {
        return Err(LockstepError::Invalid { what: "dataset-ptz", reason: format!("min_iou {min_iou} must be in (0, 1] and stride {stride} ≥ 1") });
    }
    std::fs::create_dir_all(out).map_err(|e| output_error(out, e))?;
    let mut sink = CropSink::new(out, format!("l{}", scenario.seed));
    let mut matched: std::collections::HashMap<u64, u32> = std::collections::HashMap::new();
    evaluate_hybrid_with(scenario, knn, None, lut, models, params, progress, |sim, frame, ptz_out, _| {
        if ptz_out.votes_cast.is_empty() {
            return Ok(());
        }
        let (w, h) = (frame.width as f64, frame.height as f64);
        let truth = sim.truth();
        let gray = frame.to_gray();
        for &crate::ptz::pipeline::CastVote { track_id: track, bbox: b, .. } in ptz_out.votes_cast.iter().filter(|v| v.counted) {
            let Some(class) = sample_class(&truth, b, (w, h), min_iou) else { continue };
            let k = matched.entry(track).or_default();
            *k += 1;
            if (*k - 1).is_multiple_of(stride) {
                sink.write(&gray, b, class)?;
            }
        }
        Ok(())
    })?;
    sink.finish()
}

/// The crop saved for a box: its HOG window's aspect, 1.3x for the augmentation's shifts and
/// zooms, clipped to the frame, shrunk to ≤ 240 px high; and the box in the crop's pixels.
fn crop_for_training(gray: &GrayImage, bbox: Rect, class: ObjectClass) -> (GrayImage, Rect) {
    let aspect = PtzRoute::for_class(class).window().aspect_w_over_h();
    let e = enlarge_to_aspect(bbox, aspect);
    let c = bbox.center();
    let (cw, ch) = (e.width as f64 * 1.3, e.height as f64 * 1.3);
    let x0 = (c.x - cw / 2.0).floor().max(0.0) as usize;
    let y0 = (c.y - ch / 2.0).floor().max(0.0) as usize;
    let x1 = ((c.x + cw / 2.0).ceil() as usize).min(gray.width);
    let y1 = ((c.y + ch / 2.0).ceil() as usize).min(gray.height);
    let (sw, sh) = (x1.saturating_sub(x0).max(1), y1.saturating_sub(y0).max(1));
    let s = (240.0 / sh as f64).min(1.0);
    let (ow, oh) = (((sw as f64 * s).round() as usize).max(1), ((sh as f64 * s).round() as usize).max(1));
    let mut out = GrayImage::new(ow, oh);
    // Box-average shrink (nearest when s = 1).
    for oy in 0..oh {
        let (sy0, sy1) = (y0 + (oy as f64 / s) as usize, (y0 + ((oy + 1) as f64 / s) as usize).max(y0 + (oy as f64 / s) as usize + 1).min(y1));
        for ox in 0..ow {
            let (sx0, sx1) = (x0 + (ox as f64 / s) as usize, (x0 + ((ox + 1) as f64 / s) as usize).max(x0 + (ox as f64 / s) as usize + 1).min(x1));
            let (mut acc, mut cnt) = (0u32, 0u32);
            for yy in sy0..sy1 {
                for xx in sx0..sx1 {
                    acc += gray.get(xx, yy) as u32;
                    cnt += 1;
                }
            }
            out.set(ox, oy, (acc + cnt / 2).checked_div(cnt).unwrap_or(0) as u8);
        }
    }
    let local = Rect::new((bbox.x - x0 as f64) * s, (bbox.y - y0 as f64) * s, bbox.w * s, bbox.h * s);
    (out, local)
}

/// One labelled crop read back.
#[derive(Debug, Clone, PartialEq)]
pub struct PtzCrop {
    pub file: String,
    pub class: ObjectClass,
    pub bbox: Rect,
}

/// Reads `labels.csv` of a dataset directory; errors name the line.
pub fn read_ptz_labels(dir: &Path) -> Result<Vec<PtzCrop>, LockstepError> {
    let path = dir.join("labels.csv");
    let bad = |line: usize, reason: String| LockstepError::Invalid { what: "PTZ labels", reason: format!("{}:{line}: {reason}", path.display()) };
    let text = std::fs::read_to_string(&path).map_err(|e| bad(0, e.to_string()))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 6 {
            return Err(bad(i + 1, format!("{} columns, expected 6 (file,class,x,y,w,h)", f.len())));
        }
        let class: ObjectClass = f[1].parse().map_err(|_| bad(i + 1, format!("unknown class {:?}", f[1])))?;
        let num = |k: usize| f[k].trim().parse::<f64>().map_err(|_| bad(i + 1, format!("column {k}: {:?} is not a number", f[k])));
        out.push(PtzCrop { file: f[0].to_string(), class, bbox: Rect::new(num(2)?, num(3)?, num(4)?, num(5)?) });
    }
    Ok(out)
}

/// Accuracy of trained PTZ models on held-out crops (no augmentation).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PtzTestReport {
    pub samples: usize,
    /// SVM of the true class's route (the hybrid path with a correct omni class).
    pub svm_accuracy: f64,
    /// Decider route + that SVM (the PTZ-only path).
    pub ptz_only_accuracy: f64,
    /// Share of crops the H/W decider sent to the right SVM.
    pub decider_accuracy: f64,
    pub per_class_svm: [f64; 4],
}

/// Trains the three PTZ models on the crops of `dirs` (12x augmentation) and, if `test` crops are
/// given, scores them. Returns the models, the HOG row counts and the wall time of training.
pub fn train_ptz_models(
    dirs: &[&Path],
    hog: &crate::classify::svm::SvmParams,
) -> Result<(crate::classify::svm::PtzClassifier, (usize, usize), f64), LockstepError> {
    use crate::classify::svm::{PtzExtractors, PtzTrainingSet, SvmParams};
    let cls = |e: crate::classify::ClassifyError| LockstepError::Invalid { what: "PTZ training", reason: e.to_string() };
    let mut ex = PtzExtractors::new().map_err(cls)?;
    let mut set = PtzTrainingSet::new();
    for dir in dirs {
        for c in read_ptz_labels(dir)? {
            let mat = load_crop(dir, &c)?;
            set.add(&mut ex, &mat, c.bbox, c.class, true).map_err(cls)?;
        }
    }
    let t0 = std::time::Instant::now();
    let models = set.train(hog, &SvmParams::decider()).map_err(cls)?;
    Ok((models, set.len(), t0.elapsed().as_secs_f64()))
}

fn load_crop(dir: &Path, c: &PtzCrop) -> Result<opencv::core::Mat, LockstepError> {
    let path = dir.join(&c.file);
    let g = crate::video::read_gray(&path).map_err(|e| LockstepError::Invalid { what: "PTZ crop", reason: e.to_string() })?;
    crate::video::gray_to_mat(&g).map_err(|e| LockstepError::Invalid { what: "PTZ crop", reason: format!("{}: {}", path.display(), e.message) })
}

/// Scores models on the crops of `dir`.
pub fn test_ptz_models(models: &crate::classify::svm::PtzClassifier, dir: &Path) -> Result<PtzTestReport, LockstepError> {
    use crate::classify::svm::PtzExtractors;
    let cls = |e: crate::classify::ClassifyError| LockstepError::Invalid { what: "PTZ test", reason: e.to_string() };
    let mut ex = PtzExtractors::new().map_err(cls)?;
    let (mut n, mut svm_ok, mut only_ok, mut route_ok) = (0usize, 0usize, 0usize, 0usize);
    let (mut per_n, mut per_ok) = ([0usize; 4], [0usize; 4]);
    for c in read_ptz_labels(dir)? {
        let mat = load_crop(dir, &c)?;
        let a = models.classify(&mut ex, &mat, c.bbox, Some(c.class)).map_err(cls)?;
        n += 1;
        let ok = a.hybrid == Some(c.class);
        svm_ok += ok as usize;
        only_ok += (a.ptz_only == c.class) as usize;
        route_ok += (a.ptz_only_route == PtzRoute::for_class(c.class)) as usize;
        per_n[c.class.index()] += 1;
        per_ok[c.class.index()] += ok as usize;
    }
    let r = |a: usize, b: usize| if b == 0 { f64::NAN } else { a as f64 / b as f64 };
    Ok(PtzTestReport {
        samples: n,
        svm_accuracy: r(svm_ok, n),
        ptz_only_accuracy: r(only_ok, n),
        decider_accuracy: r(route_ok, n),
        per_class_svm: [0, 1, 2, 3].map(|i| r(per_ok[i], per_n[i])),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Box and class of every crop a run wrote (file names differ between runs).
    fn kept(dir: &Path) -> Vec<(ObjectClass, [i64; 4])> {
        let q = |v: f64| (v * 10.0).round() as i64;
        read_ptz_labels(dir).unwrap().into_iter().map(|c| (c.class, [q(c.bbox.x), q(c.bbox.y), q(c.bbox.w), q(c.bbox.h)])).collect()
    }

    #[test]
    fn a_lower_least_iou_keeps_every_blob_a_higher_one_keeps_and_the_partial_ones() {
        let run = |min_iou: f64| {
            let dir = tempfile::tempdir().unwrap();
            let p = PtzDatasetParams { seconds: 8.0, zoom_factor: 0.0, stride: 1, min_iou, ..Default::default() };
            let counts = write_ptz_dataset(Scenario::load(&Scenario::default_path(), Some(1), &[]).unwrap(), &p, dir.path(), |_, _| {}).unwrap();
            let crops = kept(dir.path());
            assert_eq!(counts.iter().sum::<usize>(), crops.len());
            crops
        };
        let (strict, loose) = (run(0.7), run(0.3));
        assert!(!strict.is_empty(), "the run has whole blobs to keep");
        assert!(strict.iter().all(|c| loose.contains(c)), "the episodes are the same; only the filter differs");
        assert!(loose.len() > strict.len(), "partial blobs are kept at 0.3: {} against {}", loose.len(), strict.len());
    }

    fn repo(p: &str) -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
    }

    #[test]
    fn the_loops_own_crops_depend_only_on_the_filter_and_the_stride() {
        let knn = KnnModel::load(&repo("training/models/knn.json")).unwrap();
        let lut = Lut::load(&repo("lut/default.json")).unwrap();
        let models = PtzClassifier::load_dir(&repo("training/models")).unwrap();
        let mut params = HybridEvalParams::default();
        params.omni.seconds = 10.0;
        let run = |min_iou: f64, stride: u32| {
            let dir = tempfile::tempdir().unwrap();
            let sc = Scenario::load(&Scenario::default_path(), Some(1), &[]).unwrap();
            let counts = write_loop_dataset(sc, &knn, &lut, &models, &params, min_iou, stride, dir.path(), |_, _| {}).unwrap();
            let crops = kept(dir.path());
            assert_eq!(counts.iter().sum::<usize>(), crops.len());
            crops
        };
        let (strict, loose, sparse) = (run(0.7, 1), run(0.3, 1), run(0.3, 2));
        assert!(!strict.is_empty(), "the loop classifies whole blobs in 10 s of traffic");
        assert!(strict.iter().all(|c| loose.contains(c)), "the loop's blobs are the same; only the filter differs");
        assert!(loose.len() > strict.len(), "partial blobs are kept at 0.3: {} against {}", loose.len(), strict.len());
        assert!(sparse.iter().all(|c| loose.contains(c)));
        assert!(sparse.len() * 2 >= loose.len() && sparse.len() < loose.len(), "every other blob of a track: {} of {}", sparse.len(), loose.len());
        let dir = tempfile::tempdir().unwrap();
        let sc = Scenario::load(&Scenario::default_path(), Some(1), &[]).unwrap();
        assert!(write_loop_dataset(sc.clone(), &knn, &lut, &models, &params, 0.0, 1, dir.path(), |_, _| {}).is_err());
        assert!(write_loop_dataset(sc, &knn, &lut, &models, &params, 0.5, 0, dir.path(), |_, _| {}).is_err());
    }
}
