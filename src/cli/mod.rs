//! Command-line arguments and the dispatch to one library entry point per command.

mod lut;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(name = "hybridcam", version, about = "Hybrid omnidirectional + PTZ camera system for road scenes")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Build or check the omni-pixel → pan/tilt lookup table.
    #[command(subcommand)]
    Lut(lut::LutCommand),
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Lut(c) => lut::run(c),
    }
}
