//! Output helpers shared by the subcommands: the `-o FILE`-or-standard-output destination, files
//! written whole, and the progress bar on standard error.
//!
//! How it works: every file error carries the path in its context ("writing FILE", "creating
//! FILE"), so a failure reads the same from every subcommand; the progress bar is hidden under
//! `--quiet` and otherwise drawn on standard error, leaving standard output to the results.

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::Write;
use std::path::Path;

/// Writes `contents` to `path` as one file.
/// Fails unless `path`'s folder exists and is a folder, so that an output that cannot be written
/// is reported before any simulation runs.
pub fn check_writable(path: &Path) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        anyhow::bail!("{}: the folder {} does not exist", path.display(), dir.display());
    }
    if path.is_dir() {
        anyhow::bail!("{}: is a folder, not a file", path.display());
    }
    Ok(())
}

pub fn write_file(path: &Path, contents: impl AsRef<[u8]>) -> Result<()> {
    std::fs::write(path, contents).with_context(|| format!("writing {}", path.display()))
}

/// Writes `text` to the `-o` file, or prints it on standard output where there is none.
pub fn write_or_print(output: Option<&Path>, text: &str) -> Result<()> {
    match output {
        Some(path) => write_file(path, text),
        None => {
            print!("{text}");
            Ok(())
        }
    }
}

/// A buffered writer to the `-o` file (created now), or standard output where there is none.
pub fn writer(output: Option<&Path>) -> Result<Box<dyn Write>> {
    Ok(match output {
        Some(path) => Box::new(std::io::BufWriter::new(
            std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?,
        )),
        None => Box::new(std::io::stdout().lock()),
    })
}

/// A progress bar of `len` steps on standard error, hidden under `--quiet`.
pub fn progress(len: u64, quiet: bool) -> ProgressBar {
    if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr())
    }
}

/// [`progress`] drawn as `elapsed [bar] pos/len steps message`.
pub fn step_progress(len: u64, quiet: bool) -> ProgressBar {
    let bar = progress(len, quiet);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} steps {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// Saves a rendered image as PNG.
pub fn save_png(img: &metasurf_gpu::compare::Image, path: &Path) -> Result<()> {
    img.save_png(path).with_context(|| format!("writing {}", path.display()))
}
