//! Writes the README's contact sheet of the simulated site:
//! `cargo run --release --example contact_sheet [OUT.png] [--seed N] [--set key=value ...]`
//! (default output docs/img/contact_sheet.png, default scenario scenarios/default.toml).

use hybridcam::sim::scenario::Scenario;
use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let mut out = PathBuf::from("docs/img/contact_sheet.png");
    let (mut seed, mut sets) = (None, Vec::new());
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--seed" => seed = Some(args.next().ok_or_else(|| anyhow::anyhow!("--seed needs a value"))?.parse()?),
            "--set" => sets.push(args.next().ok_or_else(|| anyhow::anyhow!("--set needs key=value"))?),
            _ => out = PathBuf::from(a),
        }
    }
    let scenario = Scenario::load(&Scenario::default_path(), seed, &sets)?;
    hybridcam::sim::contact_sheet(scenario, &out, 180.0)?;
    println!("wrote {}", out.display());
    Ok(())
}
