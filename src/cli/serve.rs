//! `hybridcam serve`: the live service with its dashboard, on the simulated site or on the omni
//! source the config (or `--omni-source`) names.

use anyhow::Context;
use clap::Args;
use hybridcam::app::{self, Pacing, Site};
use hybridcam::classify::features::HwMode;
use hybridcam::classify::knn::KnnModel;
use hybridcam::classify::svm::{PtzClassifier, DECIDER_FILE};
use hybridcam::config::{Config, RawConfig, TOKEN_ENV};
use hybridcam::mapping::lut::Lut;
use hybridcam::sim::scenario::Scenario;
use std::net::SocketAddr;
use std::path::PathBuf;

#[derive(Debug, Clone, Args)]
pub struct ServeArgs {
    /// Service configuration TOML (see docs/api.md); every key is optional.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Scenario of the simulated site (default: the config's, else scenarios/default.toml).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Address to listen on (default 127.0.0.1:8080; beyond loopback needs a token).
    #[arg(long)]
    pub bind: Option<String>,
    /// Omni kNN model (default: training/models/knn.json).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Pan/tilt LUT (default: lut/default.json if it exists).
    #[arg(long)]
    pub lut: Option<PathBuf>,
    /// Overrides the scenario's seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Omni camera source, overriding the config's `omni.source`: a video file, a camera URL
    /// (rtsp://, http://, …) or "sim".
    #[arg(long, value_name = "FILE|URL")]
    pub omni_source: Option<String>,
}

pub fn run(args: ServeArgs) -> anyhow::Result<()> {
    let mut raw = match &args.config {
        Some(p) => RawConfig::load(p, &[])?,
        None => RawConfig::default(),
    };
    let model_given = args.model.is_some() || raw.site.model.is_some();
    if args.bind.is_some() {
        raw.server.bind = args.bind.clone();
    }
    if args.scenario.is_some() {
        raw.site.scenario = args.scenario.clone();
    }
    if args.model.is_some() {
        raw.site.model = args.model.clone();
    }
    if args.lut.is_some() {
        raw.site.lut = args.lut.clone();
    }
    if args.omni_source.is_some() {
        raw.omni.source = args.omni_source.clone();
    }
    let cfg = Config::from_raw(raw, std::env::var(TOKEN_ENV).ok())?;
    let scenario = Scenario::load(&cfg.site.scenario, args.seed, &[])
        .with_context(|| format!("loading scenario {}", cfg.site.scenario.display()))?;
    let model = if !model_given && !cfg.site.model.exists() {
        tracing::warn!(
            "no kNN model at {} (build it with `make model`); classifying with the built-in synthetic model, expect poor classes",
            cfg.site.model.display()
        );
        hybridcam::omni::bench::synthetic_model(HwMode::ImageAxes)?
    } else {
        KnnModel::load(&cfg.site.model).with_context(|| format!("loading the kNN model {}", cfg.site.model.display()))?
    };
    let lut = match &cfg.site.lut {
        Some(p) => Some(Lut::load(p)?),
        None => {
            tracing::warn!("no LUT file: PTZ pointing uses the simulated site's geometry");
            None
        }
    };
    // A folder without the PTZ models is the documented fallback (placeholder steering); a
    // model file that is there but broken is an error.
    let ptz_models = if cfg.site.ptz_models.join(DECIDER_FILE).exists() {
        Some(
            PtzClassifier::load_dir(&cfg.site.ptz_models)
                .with_context(|| format!("loading the PTZ models in {}", cfg.site.ptz_models.display()))?,
        )
    } else {
        tracing::warn!("no PTZ models in {} (build them with `hybridcam train svm`)", cfg.site.ptz_models.display());
        None
    };
    let site = Site { scenario, model, lut, ptz_models };
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    let token_hint = if cfg.server.token.is_some() { "?token=<your token>" } else { "" };
    let report = rt.block_on(app::serve(
        &cfg,
        site,
        Pacing::RealTime,
        |addr: SocketAddr| tracing::info!("dashboard at http://{addr}/{token_hint}"),
        shutdown_signal(),
    ))?;
    tracing::info!(
        "stopped after {} omni and {} PTZ frames; PTZ {}",
        report.omni_frames,
        report.ptz_frames,
        if report.ptz_homed { "sent home" } else { "could not be sent home" }
    );
    Ok(())
}

/// Ctrl-C or SIGTERM.
async fn shutdown_signal() {
    let ctrl_c = async {
        if let Err(e) = tokio::signal::ctrl_c().await {
            tracing::error!("cannot listen for Ctrl-C: {e}");
            std::future::pending::<()>().await;
        }
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(e) => {
                tracing::error!("cannot listen for SIGTERM: {e}");
                std::future::pending::<()>().await;
            }
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
}
