//! Command-line arguments and the dispatch to one library entry point per command.

mod common;
mod lut;
mod omni;
mod serve;
mod ptz_camera;
mod ptz_side;
mod sim;

use clap::{Parser, Subcommand};
use common::ScenarioArgs;
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(name = "hybridcam", version, about = "Hybrid omnidirectional + PTZ camera system for road scenes")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// The simulated site: render videos and ground truth, contact sheets.
    #[command(subcommand)]
    Sim(sim::SimCommand),
    /// Run omni detection + tracking + classification on a video or image sequence (`dir/%06d.png`).
    Detect {
        /// Anything OpenCV's VideoCapture opens.
        #[arg(long)]
        video: String,
        #[command(flatten)]
        omni: omni::OmniArgs,
        /// Confirmed tracks as MOT Challenge text (frames from 1).
        #[arg(long)]
        mot_out: Option<PathBuf>,
        /// ABL masks before clean-up, DIR/%06d.png (frames from 0).
        #[arg(long)]
        raw_masks_out: Option<PathBuf>,
        /// Cleaned masks, DIR/%06d.png.
        #[arg(long)]
        masks_out: Option<PathBuf>,
    },
    /// Extract labelled omni training samples from simulated traffic (one CSV per seed).
    Dataset {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Seeds to run (comma-separated; default: --seed or the scenario's).
        #[arg(long, value_delimiter = ',')]
        seeds: Vec<u64>,
        /// Simulated seconds per seed.
        #[arg(long, default_value_t = 300.0)]
        seconds: f64,
        /// Keep every n-th frame of an object.
        #[arg(long, default_value_t = 2)]
        stride: u64,
        /// Background model whose blobs are sampled: `site` (default), `site-colour` or `exact`;
        /// a kNN model runs well only with the background model it was trained on.
        #[arg(long, value_enum, default_value = "site")]
        abl: omni::AblChoice,
        #[arg(long)]
        out: PathBuf,
    },
    /// Train classifiers.
    #[command(subcommand)]
    Train(omni::TrainCommand),
    /// Run the system on a simulated scenario in lockstep and print the scores.
    Eval {
        #[command(flatten)]
        scenario: ScenarioArgs,
        #[command(flatten)]
        omni: omni::OmniArgs,
        /// Simulated seconds.
        #[arg(long, default_value_t = 60.0)]
        seconds: f64,
        /// One-line JSON (default: pretty JSON).
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        hybrid: omni::HybridArgs,
    },
    /// Time the hot loops.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Score outputs against ground truth (CDnet masks, MOT files).
    #[command(subcommand)]
    Score(omni::ScoreCommand),
    /// Build or check the omni-pixel → pan/tilt lookup table.
    #[command(subcommand)]
    Lut(lut::LutCommand),
    /// Run the live service with its web dashboard (on the simulated site by default).
    Serve(serve::ServeArgs),
    /// Calibrate the PTZ side on the simulated site (LUT grid samples, zoom law).
    #[command(subcommand)]
    Calib(ptz_side::CalibCommand),
    /// Extract labelled side-view PTZ crops from simulated traffic (for `train svm`).
    DatasetPtz(ptz_side::DatasetPtzArgs),
    /// Drive a real ONVIF PTZ camera: status, move, home, stop (JSON out).
    Ptz(ptz_camera::PtzArgs),
}

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// The omni loop (ABL → blobs → features → kNN → tracker) at 528x480, one thread, beside an
    /// OpenCV baseline loop measured in the same run.
    Omni {
        #[arg(long, default_value_t = 2000)]
        frames: usize,
        #[command(flatten)]
        omni: omni::OmniArgs,
        /// Use frames of this video (resized to 528x480) instead of the synthetic sequence.
        #[arg(long)]
        video: Option<String>,
        #[arg(long)]
        json: bool,
    },
    /// The PTZ loop (MOG2 → blob → crop → HOG → SVM) on simulated 1024x768 PTZ frames, one
    /// thread, beside the same loop with full-resolution MOG2 measured in the same run.
    Ptz {
        #[arg(long, default_value_t = 1000)]
        frames: usize,
        /// Distinct frames rendered before timing (played forwards and backwards).
        #[arg(long, default_value_t = 48)]
        input_frames: usize,
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Directory of the PTZ models.
        #[arg(long, default_value = "training/models")]
        ptz_models: PathBuf,
        #[arg(long)]
        json: bool,
    },
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Sim(c) => sim::run(c),
        Command::Detect { video, omni, mot_out, raw_masks_out, masks_out } => {
            omni::detect(&video, &omni, mot_out.as_deref(), raw_masks_out.as_deref(), masks_out.as_deref())
        }
        Command::Dataset { scenario, seeds, seconds, stride, abl, out } => omni::dataset(&scenario, seconds, &seeds, &out, stride, abl),
        Command::Train(c) => omni::train(c),
        Command::Eval { scenario, omni, seconds, json, hybrid } => omni::eval(&scenario, &omni, seconds, json, &hybrid),
        Command::Bench(BenchCommand::Omni { frames, omni, video, json }) => omni::bench_omni(frames, &omni, video.as_deref(), json),
        Command::Bench(BenchCommand::Ptz { frames, input_frames, scenario, ptz_models, json }) => {
            ptz_side::bench_ptz(&scenario, &ptz_models, frames, input_frames, json)
        }
        Command::Score(c) => omni::score(c),
        Command::Lut(c) => lut::run(c),
        Command::Serve(a) => serve::run(a),
        Command::Calib(c) => ptz_side::calib(c),
        Command::DatasetPtz(a) => ptz_side::dataset_ptz(&a),
        Command::Ptz(a) => ptz_camera::run(a),
    }
}
