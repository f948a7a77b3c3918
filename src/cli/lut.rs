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
    }
}
