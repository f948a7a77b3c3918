//! Arguments and helpers shared by several commands.

use anyhow::Context;
use clap::Args;
use hybridcam::sim::scenario::Scenario;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// `--scenario FILE --seed N --set key=value`, on every command that runs the simulated site.
#[derive(Debug, Clone, Args)]
pub struct ScenarioArgs {
    /// Scenario TOML (default: the shipped scenarios/default.toml).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Overrides the scenario's seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Overrides one scenario key, e.g. `--set traffic.car.rate_per_min=30` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

impl ScenarioArgs {
    pub fn path(&self) -> PathBuf {
        self.scenario.clone().unwrap_or_else(Scenario::default_path)
    }
    pub fn load(&self) -> anyhow::Result<Scenario> {
        let path = self.path();
        Scenario::load(&path, self.seed, &self.sets).with_context(|| format!("loading scenario {}", path.display()))
    }
}

/// A progress bar on a terminal, nothing otherwise (logs and CI stay clean).
pub fn progress_bar(len: u64, what: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("{msg:>10} [{bar:40}] {pos}/{len} frames ({per_sec}, eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}

/// Creates the parent directory of an output file.
pub fn ensure_parent(path: &std::path::Path) -> anyhow::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    Ok(())
}

/// Prints a value as pretty JSON on stdout.
pub fn print_json<T: serde::Serialize>(value: &T) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string_pretty(value)?);
    Ok(())
}

/// A path given relative to the repository (`lut/default.json`), found from any working directory.
pub fn repo_path(p: &Path) -> PathBuf {
    let in_repo = Path::new(env!("CARGO_MANIFEST_DIR")).join(p);
    if p.is_relative() && !p.exists() && in_repo.exists() {
        in_repo
    } else {
        p.to_path_buf()
    }
}
