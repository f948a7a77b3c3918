//! The PTZ-side commands: `calib grid|zoom`, `lut check`, `dataset-ptz`, `train svm`, `bench ptz`.

use super::common::{ensure_parent, print_json, progress_bar, ScenarioArgs};
use anyhow::Context;
use clap::Subcommand;
use hybridcam::calib::grid::{calibrate_grid, check_lut, GridCalibParams};
use hybridcam::calib::SimPtzSession;
use hybridcam::mapping::lut::{samples_to_csv, Lut};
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
