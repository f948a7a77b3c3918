//! Runs the hybrid evaluation and prints, per crossing object, its three answers and the PTZ
//! diagnosis (schedule events, still frames, frames the object was in view, blob vs true box) as
//! JSON lines, then a summary — for finding out why an object got no or a wrong PTZ vote.
//!
//! `cargo run --release --example hybrid_diag -- SECONDS SEED [MODELS_DIR] [KEY=VALUE…]`

use hybridcam::classify::knn::KnnModel;
use hybridcam::classify::svm::PtzClassifier;
use hybridcam::lockstep::hybrid_eval::{evaluate_hybrid, HybridEvalParams};
use hybridcam::mapping::lut::Lut;
use hybridcam::sim::scenario::Scenario;
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        return Err("usage: hybrid_diag SECONDS SEED [MODELS_DIR] [KEY=VALUE…]".into());
    }
    let seconds: f64 = args[1].parse()?;
    let seed: u64 = args[2].parse()?;
    let models_dir = args.get(3).map_or("training/models", |s| s.as_str());
    let sets: Vec<String> = args.iter().skip(4).cloned().collect();
    let sc = Scenario::load(&Scenario::default_path(), Some(seed), &sets)?;
    let knn = KnnModel::load(Path::new("training/models/knn.json"))?;
    let lut = Lut::load(Path::new("lut/default.json"))?;
    let models = PtzClassifier::load_dir(Path::new(models_dir))?;
    let mut p = HybridEvalParams::default();
    p.omni.seconds = seconds;
    let r = evaluate_hybrid(sc, &knn, None, &lut, &models, &p, |_, _| {})?;
    for o in &r.per_object {
        println!("{}", serde_json::to_string(o)?);
    }
    let acc = |c: &hybridcam::eval::confusion::ConfusionReport| (c.accuracy, c.classified, c.total);
    eprintln!(
        "omni {:?} ptz_only {:?} wrong {} hybrid {:?} wrong {} no_vote {} ptz_ms {:.2}",
        acc(&r.omni.classification),
        acc(&r.ptz_only.classification),
        r.ptz_only.wrong_svm,
        acc(&r.hybrid.classification),
        r.hybrid.wrong_svm,
        r.per_object.iter().filter(|o| o.ptz_frames == 0).count(),
        r.ptz_ms_per_frame
    );
    Ok(())
}
