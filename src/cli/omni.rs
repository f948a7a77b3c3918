//! The omni-side commands: `detect`, `dataset`, `train knn`, `eval`, `bench omni`, `score`.

use super::common::{ensure_parent, print_json, progress_bar, repo_path, ScenarioArgs};
use anyhow::Context;
use clap::{Args, Subcommand};
use hybridcam::class::ObjectClass;
use hybridcam::classify::dataset::{class_counts, compare_hw_modes, read_omni_dir, train_knn, write_omni_csv};
use hybridcam::classify::features::HwMode;
use hybridcam::classify::knn::{AreaScale, KnnModel, KnnParams};
use hybridcam::eval::mot::{score_mot_files, write_mot_file, MotBox};
use hybridcam::image::BgrImage;
use hybridcam::lockstep::dataset::{extract_omni_samples, ExtractParams};
use hybridcam::classify::svm::PtzClassifier;
use hybridcam::lockstep::hybrid_eval::{evaluate_hybrid, HybridEvalParams, HybridEvalReport};
use hybridcam::lockstep::omni_eval::{evaluate_omni, OmniEvalParams, OmniEvalReport};
use hybridcam::lockstep::report::{write_report, EvalReportPage, LeadRun, MatrixSection};
use hybridcam::mapping::lut::Lut;
use hybridcam::omni::abl::AblParams;
use hybridcam::omni::bench::{run as bench_run, BenchOptions};
use hybridcam::omni::bgs_eval::score_cdnet;
use hybridcam::omni::blobs::CleanupParams;
use hybridcam::omni::pipeline::{OmniConfig, OmniPipeline};
use hybridcam::track::tracker::TrackState;
use hybridcam::video::{write_gray, VideoReader};
use serde::Serialize;
use serde_json::json;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The kNN model the service and the commands load by default.
pub const DEFAULT_KNN_MODEL: &str = "training/models/knn.json";

fn default_model_path() -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(DEFAULT_KNN_MODEL);
    if p.exists() {
        p
    } else {
        PathBuf::from(DEFAULT_KNN_MODEL)
    }
}

/// The background model a command runs (`--abl`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum AblChoice {
    /// bgslibrary-identical ABL (grey, 8-bit background): the paper's reference.
    Exact,
    /// The site model on grey frames (the default; the paper's input).
    Site,
    /// The site model on colour frames (better masks, ~3.5x the ABL time).
    SiteColour,
}

impl AblChoice {
    pub fn params(self) -> AblParams {
        match self {
            AblChoice::Exact => AblParams::exact(),
            AblChoice::Site => AblParams::site(),
            AblChoice::SiteColour => AblParams::site_colour(),
        }
    }

    /// The name on the command line (clap's value name).
    fn name(self) -> String {
        clap::ValueEnum::to_possible_value(&self).map_or_else(|| format!("{self:?}"), |v| v.get_name().to_string())
    }
}

/// `--model FILE` and `--abl exact|site|site-colour`, shared by the commands that run the omni loop.
#[derive(Debug, Clone, Args)]
pub struct OmniArgs {
    /// kNN model file (default: training/models/knn.json).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Background model: `site` (default), `site-colour` or `exact` (bgslibrary-identical ABL).
    #[arg(long, value_enum, default_value = "site")]
    pub abl: AblChoice,
}

impl OmniArgs {
    fn load_model(&self) -> anyhow::Result<KnnModel> {
        let path = self.model.clone().unwrap_or_else(default_model_path);
        KnnModel::load(&path).context("loading the kNN model (rebuild the default one with `make model`)")
    }
}

#[derive(Debug, Subcommand)]
pub enum TrainCommand {
    /// Train the omni kNN classifier from `hybridcam dataset` CSV files.
    Knn {
        /// Directory of training CSVs.
        #[arg(long)]
        data: PathBuf,
        /// Output model file.
        #[arg(long, default_value = DEFAULT_KNN_MODEL)]
        out: PathBuf,
        /// Neighbours.
        #[arg(long, default_value_t = 5)]
        k: usize,
        /// H/W feature: `image` (the paper's image axes), `radial` (box aligned with the radial
        /// direction) or `auto` (compare both on --test and keep the better).
        #[arg(long, default_value = "auto")]
        hw: String,
        /// Held-out CSV directory (other seeds) for `--hw auto` and the printed test accuracy.
        #[arg(long)]
        test: Option<PathBuf>,
    },
    /// Train the PTZ HOG+SVM classifiers and the H/W decider from `dataset-ptz` crops.
    Svm(super::ptz_side::TrainSvmArgs),
}

#[derive(Debug, Subcommand)]
pub enum ScoreCommand {
    /// F-measure of ABL masks on a CDnet sequence (input/, groundtruth/, ROI.bmp, temporalROI.txt).
    Bgs {
        /// The CDnet sequence directory.
        #[arg(long)]
        dataset: PathBuf,
        /// Background model: `site` (default), `site-colour` or `exact`.
        #[arg(long, value_enum, default_value = "site")]
        abl: AblChoice,
    },
    /// F-measure of mask files (`detect --raw-masks-out/--masks-out`) against a CDnet sequence.
    Masks {
        /// The CDnet sequence directory.
        #[arg(long)]
        dataset: PathBuf,
        /// Directory of `%06d.png` masks (frame index from 0).
        #[arg(long)]
        masks: PathBuf,
    },
    /// MOTA / IDF1 of a MOT Challenge text file against ground truth.
    Mot {
        #[arg(long)]
        gt: PathBuf,
        #[arg(long)]
        hyp: PathBuf,
    },
}

pub fn detect(video: &str, omni: &OmniArgs, mot_out: Option<&Path>, raw_masks: Option<&Path>, masks: Option<&Path>) -> anyhow::Result<()> {
    let model = omni.load_model()?;
    let mut reader = VideoReader::open(video)?;
    let mut frame = BgrImage::new(0, 0);
    if !reader.read_bgr(&mut frame)? {
        anyhow::bail!("{video}: no frames");
    }
    let mut cfg = OmniConfig::for_size(frame.width, frame.height);
    cfg.abl = omni.abl.params();
    let mut pipeline = OmniPipeline::new(cfg, &model)?;
    for dir in [raw_masks, masks].into_iter().flatten() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let bar = progress_bar(reader.expected_frames().unwrap_or(0), "detect");
    let mut mot: BTreeMap<u64, Vec<MotBox>> = BTreeMap::new();
    let mut counts = [0u64; 4];
    let mut unknown = 0u64;
    let mut n = 0u64;
    loop {
        let out = pipeline.process_bgr(&frame).with_context(|| format!("{video}: frame {n}"))?;
        let boxes: Vec<MotBox> =
            out.tracks.iter().filter(|t| t.state == TrackState::Confirmed).map(|t| MotBox::new(t.id, t.bbox)).collect();
        for e in &out.events {
            if let hybridcam::omni::pipeline::OmniEvent::Classified { class, .. } = e {
                match class {
                    Some(c) => counts[c.index()] += 1,
                    None => unknown += 1,
                }
            }
        }
        if !boxes.is_empty() {
            mot.insert(n + 1, boxes);
        }
        if let Some(dir) = raw_masks {
            write_gray(&dir.join(format!("{n:06}.png")), pipeline.raw_mask())?;
        }
        if let Some(dir) = masks {
            write_gray(&dir.join(format!("{n:06}.png")), pipeline.cleaned_mask())?;
        }
        n += 1;
        bar.set_position(n);
        if !reader.read_bgr(&mut frame)? {
            break;
        }
    }
    bar.finish_and_clear();
    if let Some(path) = mot_out {
        ensure_parent(path)?;
        write_mot_file(path, &mot)?;
    }
    let times = pipeline.stage_times();
    let per_class: BTreeMap<&str, u64> = ObjectClass::ALL.iter().map(|c| (c.name(), counts[c.index()])).collect();
    print_json(&json!({
        "video": video,
        "frames": n,
        "classified": per_class,
        "unclassified": unknown,
        "omni_ms_per_frame": times.total_ns() as f64 / 1e6 / n.max(1) as f64,
        "mot_out": mot_out.map(|p| p.display().to_string()),
    }))
}

pub fn dataset(scenario: &ScenarioArgs, seconds: f64, seeds: &[u64], out: &Path, stride: u64, abl: AblChoice) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let seeds: Vec<Option<u64>> = if seeds.is_empty() { vec![scenario.seed] } else { seeds.iter().copied().map(Some).collect() };
    let mut summaries = Vec::new();
    for seed in seeds {
        let args = ScenarioArgs { seed, ..scenario.clone() };
        let sc = args.load()?;
        let seed = sc.seed;
        let bar = progress_bar(0, &format!("seed {seed}"));
        let params = ExtractParams { frame_stride: stride, abl: Some(abl.params()), ..Default::default() };
        let (samples, summary) = extract_omni_samples(sc, seconds, None, &params, |i, n| {
            bar.set_length(n);
            bar.set_position(i);
        })?;
        bar.finish_and_clear();
        let path = out.join(format!("omni_seed{seed}.csv"));
        write_omni_csv(&path, &samples)?;
        eprintln!("seed {seed}: {} samples of {:?} objects (van, car, motorcycle, pedestrian) → {}", summary.samples, summary.objects, path.display());
        summaries.push(summary);
    }
    print_json(&summaries)
}

pub fn train(cmd: TrainCommand) -> anyhow::Result<()> {
    match cmd {
        TrainCommand::Svm(a) => super::ptz_side::train_svm(&a),
        TrainCommand::Knn { data, out, k, hw, test } => {
            let train_set = read_omni_dir(&data)?;
            let test_set = test.as_deref().map(read_omni_dir).transpose()?;
            let (hw_mode, area, comparison) = match (hw.as_str(), &test_set) {
                ("image", _) => (HwMode::ImageAxes, AreaScale::Log, None),
                ("radial", _) => (HwMode::Radial, AreaScale::Log, None),
                ("auto", Some(t)) => {
                    let r = compare_hw_modes(&train_set, t)?;
                    (r.best_hw_mode, r.best_area, Some(r))
                }
                ("auto", None) => anyhow::bail!("--hw auto needs --test DIR (held-out samples) to compare the H/W modes"),
                (other, _) => anyhow::bail!("--hw {other:?}: expected image, radial or auto"),
            };
            let model = train_knn(&train_set, KnnParams { k, hw_mode, area })?;
            ensure_parent(&out)?;
            model.save(&out)?;
            let eval = test_set.as_ref().map(|t| hybridcam::classify::dataset::evaluate_knn(&model, t));
            eprintln!("wrote {} ({} samples, H/W {}, k = {k})", out.display(), train_set.len(), hw_mode.name());
            print_json(&json!({
                "model": out.display().to_string(),
                "train_counts": class_counts(&train_set),
                "hw_mode": hw_mode.name(),
                "area_scale": format!("{area:?}"),
                "comparison": comparison,
                "test": eval,
            }))
        }
    }
}

/// The PTZ side of `hybridcam eval`: on by default when the LUT and the PTZ models exist.
#[derive(Debug, Clone, Args)]
pub struct HybridArgs {
    /// Omni loop only (no PTZ-only / hybrid / follow figures).
    #[arg(long)]
    pub omni_only: bool,
    /// Pan/tilt LUT with its zoom law.
    #[arg(long, default_value = "lut/default.json")]
    pub lut: PathBuf,
    /// Directory of the PTZ models (`train svm` output).
    #[arg(long, default_value = "training/models")]
    pub ptz_models: PathBuf,
    /// Follow objects of this class (default: classify jobs only, no following).
    #[arg(long)]
    pub target_class: Option<ObjectClass>,
    /// Lead law: paper, delay or none.
    #[arg(long, default_value = "delay")]
    pub lead: String,
    /// Do not zoom while following.
    #[arg(long)]
    pub no_follow_zoom: bool,
    /// Write every following frame (pose, command, the target's true PTZ box) to this CSV file.
    #[arg(long)]
    pub follow_trace: Option<PathBuf>,
    /// Also write DIR/index.html (confusion matrices; with --target-class the follow figures of
    /// every lead law, each from its own run on the same seed) and DIR/eval.json.
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
}

/// The lead laws in the report's order.
const LEADS: [&str; 3] = ["paper", "delay", "none"];

/// `--follow-trace`: one CSV line per following frame (empty fields where a value is missing).
fn write_follow_trace(path: &Path, rows: &[hybridcam::lockstep::hybrid_eval::FollowTraceRow]) -> anyhow::Result<()> {
    use std::fmt::Write as _;
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.3}"));
    let mut s = String::from("t_s,job_s,track,object,box_x,box_y,box_w,box_h,on_target,omni_object,cx,cy,vx,vy,pan,tilt,zoom,moving,cmd_pan,cmd_tilt,cmd_zoom,origin_track\n");
    for r in rows {
        let b = r.ptz_box;
        let _ = writeln!(
            s,
            "{:.3},{:.3},{},{},{},{},{},{},{},{},{:.2},{:.2},{:.3},{:.3},{},{},{},{},{},{},{},{}",
            r.t_s, r.job_s, r.track, r.object.map_or(String::new(), |o| o.to_string()),
            opt(b.map(|b| b.x)), opt(b.map(|b| b.y)), opt(b.map(|b| b.w)), opt(b.map(|b| b.h)),
            r.on_target as u8, r.omni_object.map_or(String::new(), |o| o.to_string()), r.track_centroid.x, r.track_centroid.y, r.track_velocity.x, r.track_velocity.y,
            opt(r.pose.map(|p| p.pan_deg)), opt(r.pose.map(|p| p.tilt_deg)), opt(r.pose.map(|p| p.zoom)), r.moving as u8,
            opt(r.target.map(|p| p.pan_deg)), opt(r.target.map(|p| p.tilt_deg)), opt(r.target.map(|p| p.zoom)), r.origin_track,
        );
    }
    ensure_parent(path)?;
    std::fs::write(path, s).map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))
}

/// `hybridcam eval --json`. The omni keys are those of the omni-only evaluation; `ptz_only`,
/// `hybrid` and `follow` are added by the PTZ side.
#[derive(Debug, Serialize)]
struct EvalJson {
    scenario: String,
    seed: u64,
    seconds: f64,
    objects: u64,
    omni: serde_json::Value,
    counting: serde_json::Value,
    tracking: serde_json::Value,
    timing: serde_json::Value,
    #[serde(skip_serializing_if = "Option::is_none")]
    ptz_only: Option<serde_json::Value>,
    #[serde(skip_serializing_if = "Option::is_none")]
    hybrid: Option<serde_json::Value>,
    /// The paper's hybrid rule on the same votes (the decided omni class picks the SVM, which
    /// alone decides).
    #[serde(skip_serializing_if = "Option::is_none")]
    hybrid_paper: Option<serde_json::Value>,
    /// Hybrid where the PTZ voted, omni otherwise: the class the system reports.
    #[serde(skip_serializing_if = "Option::is_none")]
    system: Option<serde_json::Value>,
    #[serde(skip_serializing_if = "Option::is_none")]
    follow: Option<serde_json::Value>,
    #[serde(skip_serializing_if = "Option::is_none")]
    lead: Option<String>,
}

/// The `omni` / `ptz_only` / `hybrid` object of `eval --json`.
fn classification_json(c: &hybridcam::eval::confusion::ConfusionReport, wrong_svm: Option<u64>) -> serde_json::Value {
    let per_class: BTreeMap<&str, f64> = ObjectClass::ALL.iter().map(|k| (k.name(), c.per_class.get(*k).recall)).collect();
    let mut v = json!({
        "accuracy": c.accuracy,
        "per_class": per_class,
        "confusion": c.confusion,
        "unclassified": c.unclassified,
        "classified": c.classified,
        "total": c.total,
    });
    if let Some(w) = wrong_svm {
        v["wrong_svm"] = json!(w);
    }
    v
}

pub fn eval(scenario: &ScenarioArgs, omni: &OmniArgs, seconds: f64, json_out: bool, hybrid: &HybridArgs) -> anyhow::Result<()> {
    let model = omni.load_model()?;
    let (lut_path, models_path) = (repo_path(&hybrid.lut), repo_path(&hybrid.ptz_models));
    let ptz_side = !hybrid.omni_only && lut_path.exists() && models_path.exists();
    if !hybrid.omni_only && !ptz_side {
        if hybrid.target_class.is_some() {
            anyhow::bail!("--target-class needs the LUT {} and the PTZ models in {}", lut_path.display(), models_path.display());
        }
        eprintln!("no LUT at {} or no PTZ models in {}: omni figures only", lut_path.display(), models_path.display());
    }
    let lead = hybridcam::lockstep::hybrid_eval::lead_by_name(&hybrid.lead)?;
    let sc = scenario.load()?;
    let seed = sc.seed;
    let bar = progress_bar(0, "eval");
    // The site calibration is applied by the lockstep run; only the ABL mode can change here.
    let abl = (omni.abl != AblChoice::Site).then(|| omni.abl.params());
    let params = OmniEvalParams { seconds, abl, ..Default::default() };
    let tick = |i, n| {
        bar.set_length(n);
        bar.set_position(i);
    };
    let mut lead_runs = Vec::new();
    let (r, h): (OmniEvalReport, Option<HybridEvalReport>) = if ptz_side {
        let lut = Lut::load(&lut_path)?;
        let models = PtzClassifier::load_dir(&models_path)?;
        let hp = HybridEvalParams { omni: params, lead, target_class: hybrid.target_class, follow_zoom: !hybrid.no_follow_zoom, ..Default::default() };
        let h = evaluate_hybrid(sc.clone(), &model, None, &lut, &models, &hp, tick)?;
        if let (Some(_), Some(f)) = (&hybrid.report, h.follow) {
            // The lead comparison: the other laws on the same seed and seconds.
            for name in LEADS {
                let follow = if name == hybrid.lead {
                    f
                } else {
                    eprintln!("report: following with --lead {name}");
                    let hp = HybridEvalParams { lead: hybridcam::lockstep::hybrid_eval::lead_by_name(name)?, ..hp };
                    let other = evaluate_hybrid(sc.clone(), &model, None, &lut, &models, &hp, tick)?;
                    other.follow.context("a follow run without follow figures")?
                };
                lead_runs.push(LeadRun { lead: name.to_string(), follow });
            }
        }
        (h.omni.clone(), Some(h))
    } else {
        (evaluate_omni(sc, &model, None, &params, tick)?, None)
    };
    bar.finish_and_clear();
    if let (Some(path), Some(h)) = (&hybrid.follow_trace, &h) {
        write_follow_trace(path, &h.follow_trace)?;
        eprintln!("wrote {} ({} following frames)", path.display(), h.follow_trace.len());
    }
    let mut timing = json!({ "omni_ms_per_frame": r.omni_ms_per_frame, "frames": r.frames });
    if let Some(h) = &h {
        timing["ptz_ms_per_frame"] = json!(h.ptz_ms_per_frame);
    }
    let out = EvalJson {
        scenario: scenario.path().display().to_string(),
        seed,
        seconds,
        objects: r.objects,
        omni: classification_json(&r.classification, None),
        counting: json!({ "truth": r.counting_truth, "counted": r.counting_counted, "accuracy": r.counting_accuracy, "spurious_tracks": r.spurious_tracks }),
        tracking: json!({
            "mota": r.tracking.mota, "idf1": r.tracking.idf1, "id_switches": r.tracking.id_switches,
            "motp": r.tracking.motp, "fp": r.tracking.fp, "fn": r.tracking.fn_, "fragmentations": r.tracking.fragmentations,
        }),
        timing,
        ptz_only: h.as_ref().map(|h| classification_json(&h.ptz_only.classification, Some(h.ptz_only.wrong_svm))),
        hybrid: h.as_ref().map(|h| classification_json(&h.hybrid.classification, Some(h.hybrid.wrong_svm))),
        hybrid_paper: h.as_ref().map(|h| classification_json(&h.hybrid_paper.classification, Some(h.hybrid_paper.wrong_svm))),
        system: h.as_ref().map(|h| classification_json(&h.system, None)),
        follow: h.as_ref().and_then(|h| h.follow).map(|f| json!(f)),
        lead: h.as_ref().map(|_| hybrid.lead.clone()),
    };
    if let Some(dir) = &hybrid.report {
        let mut json = serde_json::to_value(&out)?;
        if !lead_runs.is_empty() {
            json["lead_comparison"] = json!(lead_runs);
        }
        let section = |title: &str, report: &hybridcam::eval::confusion::ConfusionReport, wrong_svm| MatrixSection { title: title.into(), report: report.clone(), wrong_svm };
        let mut matrices = vec![section("omni", &r.classification, None)];
        if let Some(h) = &h {
            matrices.push(section("PTZ-only", &h.ptz_only.classification, Some(h.ptz_only.wrong_svm)));
            matrices.push(section("hybrid", &h.hybrid.classification, Some(h.hybrid.wrong_svm)));
            matrices.push(section("hybrid, the paper's rule", &h.hybrid_paper.classification, Some(h.hybrid_paper.wrong_svm)));
            matrices.push(section("system (hybrid, else omni)", &h.system, None));
        }
        let page = EvalReportPage {
            scenario: out.scenario.clone(),
            seed,
            seconds,
            target_class: hybrid.target_class.filter(|_| h.is_some()),
            follow_zoom: !hybrid.no_follow_zoom,
            matrices,
            leads: lead_runs,
        };
        let html = write_report(dir, &page, &json)?;
        eprintln!("wrote {}", html.display());
    }
    if json_out {
        println!("{}", serde_json::to_string(&out)?);
    } else {
        print_json(&out)?;
    }
    Ok(())
}

pub fn bench_omni(frames: usize, omni: &OmniArgs, video: Option<&str>, json_out: bool) -> anyhow::Result<()> {
    let model = match &omni.model {
        Some(_) => Some(omni.load_model()?),
        None => KnnModel::load(&default_model_path()).ok(),
    };
    let r = bench_run(&BenchOptions { frames, abl: omni.abl.params(), video, model: model.as_ref() })?;
    if json_out {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        print_json(&r)?;
    }
    Ok(())
}

pub fn score(cmd: ScoreCommand) -> anyhow::Result<()> {
    match cmd {
        ScoreCommand::Bgs { dataset, abl } => {
            let s = score_cdnet(&dataset, &abl.params(), &CleanupParams::default())?;
            print_json(&json!({ "dataset": dataset.display().to_string(), "abl": abl.name(), "scores": s }))
        }
        ScoreCommand::Masks { dataset, masks } => {
            let s = hybridcam::omni::bgs_eval::CdnetSequence::load(&dataset)?.score_mask_files(&masks)?;
            print_json(&json!({ "dataset": dataset.display().to_string(), "masks": masks.display().to_string(), "scores": s }))
        }
        ScoreCommand::Mot { gt, hyp } => print_json(&score_mot_files(&gt, &hyp)?),
    }
}

