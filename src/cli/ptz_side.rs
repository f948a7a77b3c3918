//! The PTZ-side commands: `calib grid|zoom`, `lut check`, `dataset-ptz`, `train svm`, `bench ptz`.

use super::common::{ensure_parent, print_json, progress_bar, repo_path, ScenarioArgs};
use anyhow::Context;
use clap::Subcommand;
use hybridcam::calib::grid::{calibrate_grid, check_lut, GridCalibParams};
use hybridcam::calib::zoom::{collect_zoom_samples, fit_zoom, zoom_samples_csv, ZoomCalibParams};
use hybridcam::calib::SimPtzSession;
use hybridcam::class::ObjectClass;
use hybridcam::mapping::lut::{samples_to_csv, Lut};
use hybridcam::lockstep::ptz_dataset::{test_ptz_models, train_ptz_models, write_loop_dataset, write_ptz_dataset, PtzDatasetParams};
use hybridcam::sim::scenario::Scenario;
use hybridcam::sim::Simulator;
use std::path::PathBuf;

#[derive(Debug, Subcommand)]
pub enum CalibCommand {
    /// Collect LUT grid samples on the simulated site: steer the PTZ onto a ground marker at each
    /// road grid point until it is centred (closed loop on the PTZ image).
    Grid {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Grid step, omni pixels.
        #[arg(long, default_value_t = 24.0)]
        step: f64,
        /// Output samples CSV.
        #[arg(long, default_value = "calib/grid_samples.csv")]
        out: PathBuf,
    },
    /// Collect zoom samples (omni bbox area, zoom that frames the object) from simulated objects of
    /// one class, fit the zoom law and store it in the LUT file.
    Zoom {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// LUT file to store the fitted law in (rewritten in place).
        #[arg(long, default_value = "lut/default.json")]
        lut: PathBuf,
        /// Class of the calibration object.
        #[arg(long, default_value = "car")]
        class: ObjectClass,
        /// Fraction of the PTZ frame height the object should fill.
        #[arg(long, default_value_t = 0.6)]
        fill: f64,
        #[arg(long, default_value_t = 150)]
        samples: usize,
        /// Samples CSV written beside.
        #[arg(long, default_value = "calib/zoom_samples.csv")]
        out: PathBuf,
    },
}

/// The installer calibrates on a quiet road: the simulated traffic is switched off.
fn quiet(mut s: Scenario) -> Scenario {
    for c in [&mut s.traffic.car, &mut s.traffic.van, &mut s.traffic.motorcycle, &mut s.traffic.pedestrian] {
        c.rate_per_min = 0.0;
    }
    s
}

pub fn calib(cmd: CalibCommand) -> anyhow::Result<()> {
    match cmd {
        CalibCommand::Grid { scenario, step, out } => {
            let sc = quiet(scenario.load()?);
            let mut session = SimPtzSession::new(Simulator::new(sc)?)?;
            let bar = progress_bar(0, "calib");
            let params = GridCalibParams { step_px: step, ..Default::default() };
            let (spec, samples, report) = calibrate_grid(&mut session, &params, |i, n| {
                bar.set_length(n as u64);
                bar.set_position(i as u64);
            })?;
            bar.finish_and_clear();
            ensure_parent(&out)?;
            std::fs::write(&out, samples_to_csv(&spec, &samples)).with_context(|| format!("writing {}", out.display()))?;
            eprintln!("wrote {} ({} of {} road + margin grid points valid)", out.display(), report.valid, report.road_points + report.margin_points);
            print_json(&report)
        }
        CalibCommand::Zoom { scenario, lut, class, fill, samples, out } => {
            let sc = scenario.load()?;
            let max_zoom = sc.ptz.zoom_max;
            let mut lut_file = Lut::load(&lut)?;
            let mut sim = Simulator::new(sc)?;
            let bar = progress_bar(samples as u64, "zoom");
            let params = ZoomCalibParams { class, fill, samples, ..Default::default() };
            let zs = collect_zoom_samples(&mut sim, &params, |i, _| bar.set_position(i as u64))?;
            bar.finish_and_clear();
            let (law, rms) = fit_zoom(&zs, max_zoom)?;
            ensure_parent(&out)?;
            std::fs::write(&out, zoom_samples_csv(&zs)).with_context(|| format!("writing {}", out.display()))?;
            lut_file.set_zoom_law(Some(law));
            lut_file.save(&lut)?;
            eprintln!("wrote {} and the zoom law into {}", out.display(), lut.display());
            print_json(&serde_json::json!({ "samples": zs.len(), "law": law, "rms_log_error": rms, "class": class.name(), "fill": fill }))
        }
    }
}

/// `hybridcam lut check`.
pub fn lut_check(lut: &std::path::Path, scenario: &ScenarioArgs, points: usize, json: bool) -> anyhow::Result<()> {
    let lut = Lut::load(lut)?;
    let sim = Simulator::new(quiet(scenario.load()?))?;
    let r = check_lut(&lut, &sim, points, 7)?;
    if json {
        println!("{}", serde_json::to_string(&r)?);
        Ok(())
    } else {
        print_json(&r)
    }
}

/// `hybridcam train svm` arguments.
#[derive(Debug, clap::Args)]
pub struct TrainSvmArgs {
    /// `dataset-ptz` directory (crops + labels.csv); repeatable.
    #[arg(long, required = true)]
    pub data: Vec<PathBuf>,
    /// Held-out `dataset-ptz` directory (other seed) to score on.
    #[arg(long)]
    pub test: Option<PathBuf>,
    #[arg(long, default_value = "training/models/")]
    pub out: PathBuf,
    /// SVM cost C of the HOG SVMs.
    #[arg(long, default_value_t = 0.1)]
    pub c: f64,
}

pub fn train_svm(a: &TrainSvmArgs) -> anyhow::Result<()> {
    let dirs: Vec<&std::path::Path> = a.data.iter().map(|d| d.as_path()).collect();
    let hog = hybridcam::classify::svm::SvmParams { c: a.c, ..Default::default() };
    let (models, rows, train_s) = train_ptz_models(&dirs, &hog)?;
    models.save_dir(&a.out)?;
    let test = a.test.as_deref().map(|t| test_ptz_models(&models, t)).transpose()?;
    eprintln!("wrote {}", a.out.display());
    print_json(&serde_json::json!({
        "hog_rows": { "pedestrian_motorcycle": rows.0, "car_van": rows.1 },
        "train_s": train_s,
        "decider_threshold_hw": models.decider.threshold(),
        "test": test,
    }))
}

#[derive(Debug, clap::Args)]
pub struct DatasetPtzArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    #[arg(long, default_value_t = 120.0)]
    seconds: f64,
    /// LUT file whose zoom law sets the zoom (default: the paper's law; with `--from-loop`, the
    /// LUT the loop steers by, default lut/default.json).
    #[arg(long)]
    lut: Option<PathBuf>,
    /// Zoom of each episode's view as a fraction of the zoom law (at least 1x); the live
    /// classify views are at 1x on the simulated site (`classify_fill`), so 0 gives crops like
    /// theirs. Not used with `--from-loop`, whose views are the loop's own.
    #[arg(long, default_value_t = 0.35)]
    zoom_factor: f64,
    /// Least IoU between a blob and the object's true PTZ box for the blob to be kept; lower
    /// keeps the partial blobs (a roof lost to the background, a shadow joined) the live
    /// loop also classifies.
    #[arg(long, default_value_t = 0.5)]
    min_iou: f64,
    /// MOG2's shadow threshold for the blobs (default: the live loop's); give the one the
    /// models will run with, since it decides how much of a pale body a blob keeps.
    #[arg(long)]
    shadow_threshold: Option<f64>,
    /// The closing of the foreground mask for the blobs, full-resolution px (default: the live
    /// loop's); like the shadow threshold, give the one the models will run with.
    #[arg(long)]
    close_px: Option<f64>,
    /// Take the crops from the whole system running as in `eval` (the blobs the live loop
    /// classifies, merges and half-absorbed bodies included) instead of one-object episodes.
    #[arg(long)]
    from_loop: bool,
    /// With `--from-loop`: keep every n-th matching blob of a track.
    #[arg(long, default_value_t = 2)]
    stride: u32,
    /// With `--from-loop`: the PTZ models the loop runs with (its blobs do not depend on them).
    #[arg(long, default_value = "training/models/")]
    ptz_models: PathBuf,
    /// With `--from-loop`: the omni kNN model (default: training/models/knn.json).
    #[arg(long)]
    knn: Option<PathBuf>,
    #[arg(long)]
    out: PathBuf,
}

/// `hybridcam dataset-ptz`.
pub fn dataset_ptz(a: &DatasetPtzArgs) -> anyhow::Result<()> {
    if !(a.zoom_factor.is_finite() && a.zoom_factor >= 0.0) {
        anyhow::bail!("--zoom-factor {}: must be a finite number ≥ 0", a.zoom_factor);
    }
    if !(a.min_iou > 0.0 && a.min_iou <= 1.0) {
        anyhow::bail!("--min-iou {}: must be in (0, 1]", a.min_iou);
    }
    if a.stride == 0 {
        anyhow::bail!("--stride 0: must be ≥ 1");
    }
    let mut foreground = hybridcam::ptz::foreground::ForegroundParams::default();
    if let Some(t) = a.shadow_threshold {
        foreground.shadow_threshold = t;
    }
    if let Some(c) = a.close_px {
        foreground.close_px = c;
    }
    foreground.validate().map_err(|e| match e {
        hybridcam::ptz::foreground::ForegroundError::Param { name: "close_px", .. } => anyhow::anyhow!("--close-px {}: {e}", foreground.close_px),
        _ => anyhow::anyhow!("--shadow-threshold {}: {e}", foreground.shadow_threshold),
    })?;
    let sc = a.scenario.load()?;
    let counts = if a.from_loop {
        let lut_path = repo_path(a.lut.as_deref().unwrap_or(std::path::Path::new("lut/default.json")));
        let lut = Lut::load(&lut_path)?;
        let models = hybridcam::classify::svm::PtzClassifier::load_dir(&repo_path(&a.ptz_models))?;
        let knn_path = a.knn.clone().unwrap_or_else(|| repo_path(std::path::Path::new(super::omni::DEFAULT_KNN_MODEL)));
        let knn = hybridcam::classify::knn::KnnModel::load(&knn_path)?;
        let mut params = hybridcam::lockstep::hybrid_eval::HybridEvalParams { foreground, ..Default::default() };
        params.omni.seconds = a.seconds;
        let bar = progress_bar(0, "dataset");
        let counts = write_loop_dataset(sc, &knn, &lut, &models, &params, a.min_iou, a.stride, &a.out, |i, n| {
            bar.set_length(n);
            bar.set_position(i);
        })?;
        bar.finish_and_clear();
        counts
    } else {
        let law = match &a.lut {
            Some(p) => Lut::load(p)?.zoom_law().copied().unwrap_or_else(hybridcam::mapping::zoom::ZoomLaw::paper_default),
            None => hybridcam::mapping::zoom::ZoomLaw::paper_default(),
        };
        let params = PtzDatasetParams { seconds: a.seconds, zoom_law: law, zoom_factor: a.zoom_factor, min_iou: a.min_iou, foreground, ..Default::default() };
        let bar = progress_bar((a.seconds * 10.0) as u64, "dataset");
        let counts = write_ptz_dataset(sc, &params, &a.out, |t, _| bar.set_position((t * 10.0) as u64))?;
        bar.finish_and_clear();
        counts
    };
    let by: std::collections::BTreeMap<&str, usize> = ObjectClass::ALL.iter().map(|c| (c.name(), counts[c.index()])).collect();
    print_json(&serde_json::json!({ "out": a.out.display().to_string(), "crops": by }))
}

pub fn bench_ptz(scenario: &ScenarioArgs, models: &std::path::Path, frames: usize, input_frames: usize, json: bool) -> anyhow::Result<()> {
    use hybridcam::ptz::bench;
    let models = hybridcam::classify::svm::PtzClassifier::load_dir(&repo_path(models))?;
    let input = bench::ptz_frames(scenario.load()?, input_frames.max(1), 5.0)?;
    let r = bench::run(&input, &models, hybridcam::ptz::foreground::ForegroundParams::default(), frames)?;
    if json {
        println!("{}", serde_json::to_string(&r)?);
        Ok(())
    } else {
        print_json(&r)
    }
}
