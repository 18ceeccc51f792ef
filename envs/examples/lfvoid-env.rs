//! The `lfvoid env` commands on their own, on a headless device: the same command definitions the
//! `lfvoid` binary mounts (src/cli/env.rs), so they are built and exercised with this crate.
//!
//! `cargo run --release -p lfvoid-envs --example lfvoid-env -- render --task push --out push.png`

#[path = "../../src/cli/env.rs"]
mod env;

use clap::Parser;

/// Tabletop task tools.
#[derive(Parser)]
struct Cli {
    #[command(subcommand)]
    command: env::EnvCommand,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let (device, queue) = lfvoid_envs::gpu::headless_device()?;
    env::run(cli.command, &device, &queue)
}
