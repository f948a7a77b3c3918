//! `hybridcam sim render|contact-sheet`.

use super::common::ScenarioArgs;
use clap::Subcommand;
use hybridcam::sim::render::{contact_sheet, render_to_dir, RenderOptions};
use std::path::PathBuf;

#[derive(Debug, Subcommand)]
pub enum SimCommand {
    /// Render the simulated site to DIR/omni.avi, DIR/ptz.avi, DIR/truth.jsonl, DIR/omni_gt.txt.
    Render {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Simulated seconds to render.
        #[arg(long, default_value_t = 20.0)]
        seconds: f64,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// CSV of timed PTZ poses `t_s,pan_deg,tilt_deg,zoom` (default: PTZ at home).
        #[arg(long)]
        ptz_path: Option<PathBuf>,
    },
    /// Write a PNG contact sheet of omni frames and PTZ close-ups of each class.
    ContactSheet {
        #[command(flatten)]
        scenario: ScenarioArgs,
        #[arg(long, default_value = "docs/img/contact_sheet.png")]
        out: PathBuf,
    },
}

pub fn run(cmd: SimCommand) -> anyhow::Result<()> {
    match cmd {
        SimCommand::Render { scenario, seconds, out, ptz_path } => {
            let sc = scenario.load()?;
            let opts = RenderOptions { seconds, out_dir: out, ptz_path, progress: true };
            let s = render_to_dir(sc, &opts)?;
            eprintln!(
                "rendered {} frames ({} objects seen):\n  {}\n  {}\n  {}\n  {}",
                s.frames,
                s.objects_seen,
                s.omni_video.display(),
                s.ptz_video.display(),
                s.truth_jsonl.display(),
                s.omni_mot.display()
            );
            Ok(())
        }
        SimCommand::ContactSheet { scenario, out } => {
            super::common::ensure_parent(&out)?;
            contact_sheet(scenario.load()?, &out, 120.0)?;
            eprintln!("wrote {}", out.display());
            Ok(())
        }
    }
}
