//! `hybridcam lut build|check`.

use anyhow::Context;
use clap::Subcommand;
use hybridcam::mapping::lut::{read_samples, Lut};
use std::path::PathBuf;

#[derive(Debug, Subcommand)]
pub enum LutCommand {
    /// Build a LUT file from grid samples (`calib grid` output).
    Build {
        /// Grid samples CSV.
        #[arg(long)]
        samples: PathBuf,
        /// Output LUT JSON (e.g. lut/default.json).
        #[arg(long)]
        out: PathBuf,
    },
    /// Pointing errors of a LUT against the simulated site's truth over random road points.
    Check {
        #[arg(long)]
        lut: PathBuf,
        #[command(flatten)]
        scenario: super::common::ScenarioArgs,
        /// Random road points to test.
        #[arg(long, default_value_t = 2000)]
        points: usize,
        #[arg(long)]
        json: bool,
    },
}

pub fn run(cmd: LutCommand) -> anyhow::Result<()> {
    match cmd {
        LutCommand::Build { samples, out } => {
            let (spec, points) = read_samples(&samples)?;
            let lut = Lut::build(spec, &points, &samples.display().to_string())
                .with_context(|| format!("building a LUT from {}", samples.display()))?;
            if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
            }
            lut.save(&out)?;
            let (valid, all) = lut.valid_points();
            eprintln!("wrote {} ({valid} of {all} grid points valid)", out.display());
            Ok(())
        }
        LutCommand::Check { lut, scenario, points, json } => super::ptz_side::lut_check(&lut, &scenario, points, json),
    }
}
