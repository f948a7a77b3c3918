//! The PTZ-side commands: `calib grid|zoom`, `lut check`, `dataset-ptz`, `train svm`, `bench ptz`.

use super::common::{ensure_parent, print_json, progress_bar, ScenarioArgs};
use anyhow::Context;
use clap::Subcommand;
use hybridcam::calib::grid::{calibrate_grid, check_lut, GridCalibParams};
use hybridcam::calib::zoom::{collect_zoom_samples, fit_zoom, zoom_samples_csv, ZoomCalibParams};
use hybridcam::calib::SimPtzSession;
use hybridcam::class::ObjectClass;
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
