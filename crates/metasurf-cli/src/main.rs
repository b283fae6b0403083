//! The `metasurf` command line.
//!
//! How it works: clap parses the global flags and a subcommand into [`Cli`]; each subcommand is
//! a module of its own holding its argument struct beside its `run` (as splashsurf's `cli.rs`
//! hands each subcommand to its module), and `main` only dispatches. Every `run` returns
//! `anyhow::Result`, so every failure reaches the user as one message with its context chain,
//! and the exit code is 1.

mod args;
mod bench;
mod compare;
mod info;
mod output;
mod render;
mod scenes;
mod simulate;
mod view;

use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(
    name = "metasurf",
    version,
    about = "Point-based visualisation of metaballs and SPH fluids"
)]
struct Cli {
    /// Print less (no progress bar).
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    quiet: bool,
    /// Print more: the effective settings (JSON) on standard error before running.
    #[arg(short, long, global = true)]
    verbose: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a scene (CPU reference, or --gpu) and print surface-quality metrics over simulated time.
    Simulate(simulate::SimulateArgs),
    /// List the GPU adapters, their features, and the one metasurf chooses.
    Info(info::InfoArgs),
    /// Time every GPU pass (median, p95) for every atom structure and neighbour search, beside
    /// the card's copy bandwidth.
    Bench(bench::BenchArgs),
    /// Render a scene to PNG: the chapter's splats (points) or the ray-traced exact field.
    Render(render::RenderArgs),
    /// Render one scene by every method from the same view; report each one's FLIP and PSNR
    /// against the ray-traced image and its GPU time; write them side by side.
    Compare(compare::CompareArgs),
    /// List the built-in scenes, or print one as TOML to copy and edit.
    Scenes(scenes::ScenesArgs),
    /// Open a window on a scene or particle files: orbit, play, switch methods and parameters
    /// live, split view with FLIP, GPU timings, screenshots and MP4 recording (`--keys` lists
    /// the keys).
    View(view::ViewArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(args) => simulate::run(args, cli.quiet, cli.verbose),
        Command::Scenes(args) => scenes::run(args),
        Command::Info(args) => info::run(args),
        Command::Bench(args) => bench::run(args, cli.quiet),
        Command::Render(args) => render::run(args, cli.quiet),
        Command::Compare(args) => compare::run(args, cli.quiet),
        Command::View(args) => view::run(args),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
