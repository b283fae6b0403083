//! `metasurf scenes`: the built-in scenes with their descriptions, or one of them as TOML.
//!
//! How it works: the scenes are TOML sources compiled into metasurf-core (`BUILTIN`, and the scenes at scale, `LARGE`); the list
//! parses each one for its description, and `--show NAME` prints a source unchanged, to copy,
//! edit and pass back with `--scene FILE`.

use anyhow::{bail, Result};
use clap::Args;
use metasurf_core::scene::{Scene, BUILTIN, DEFAULT_SCENE, LARGE};

#[derive(Args, Debug)]
pub struct ScenesArgs {
    /// Print this scene's TOML.
    #[arg(long)]
    show: Option<String>,
}

pub fn run(args: ScenesArgs) -> Result<()> {
    if let Some(name) = args.show {
        let Some((_, src)) = BUILTIN.iter().chain(&LARGE).find(|(n, _)| *n == name) else {
            bail!("no built-in scene '{name}' (try `metasurf scenes`)");
        };
        print!("{src}");
        return Ok(());
    }
    for (name, _) in BUILTIN {
        let s = Scene::load(name)?;
        let marker = if name == DEFAULT_SCENE { " (default)" } else { "" };
        println!("{name:<10}{marker}\n    {}", s.description);
    }
    println!("\nat scale (position-based fluids on the GPU; for a real GPU):");
    for (name, _) in LARGE {
        println!("{name:<10}\n    {}", Scene::load(name)?.description);
    }
    Ok(())
}
