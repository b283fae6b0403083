//! Output helpers shared by the subcommands: the `-o FILE`-or-standard-output destination, files
//! written whole, and the progress bar on standard error.
//!
//! How it works: every file error carries the path in its context ("writing FILE", "creating
//! FILE"), so a failure reads the same from every subcommand; the progress bar is hidden under
//! `--quiet` and otherwise drawn on standard error, leaving standard output to the results.

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use metasurf_gpu::render::Frame;
use std::io::Write;
use std::path::{Path, PathBuf};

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

/// Saves a rendered frame as PNG, from its mapped staging buffer where it is still there.
pub fn save_frame_png(frame: &Frame, path: &Path) -> Result<()> {
    frame
        .save_png(path)
        .map_err(|e| anyhow::anyhow!(e))
        .with_context(|| format!("writing {}", path.display()))
}

/// PNG frames encoded and written on worker threads while the GPU renders the next ones: the
/// frame loop hands an image over and goes on (it waits only when [`PngWriter::QUEUE`] images
/// per worker are already waiting, which bounds the memory). A write that fails is reported
/// by the next [`PngWriter::write`] or by [`PngWriter::finish`]; from then on no frame that a
/// worker has not yet taken is written. Dropped without `finish` (a `?` in the loop), it
/// still waits for the frames already taken, so no PNG is left half written. By hand on
/// `std::thread` and a bounded channel: the loop needs back pressure and one error, not a task
/// system.
pub struct PngWriter {
    sender: Option<std::sync::mpsc::SyncSender<(Frame, PathBuf)>>,
    workers: Vec<std::thread::JoinHandle<()>>,
    error: std::sync::Arc<std::sync::Mutex<Option<anyhow::Error>>>,
    /// Set by the first failed write and never cleared: the workers write nothing after it.
    failed: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl PngWriter {
    /// Images waiting per worker, at most.
    pub const QUEUE: usize = 2;

    /// A writer with `workers` threads; 0: each frame is written by [`Self::write`] itself, on the
    /// caller's thread (the loop waits for it).
    pub fn new(workers: usize) -> Self {
        let (sender, receiver) =
            std::sync::mpsc::sync_channel::<(Frame, PathBuf)>(workers.max(1) * Self::QUEUE);
        let receiver = std::sync::Arc::new(std::sync::Mutex::new(receiver));
        let error = std::sync::Arc::new(std::sync::Mutex::new(None));
        let failed = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let workers = (0..workers)
            .map(|_| {
                let (receiver, error, failed) = (receiver.clone(), error.clone(), failed.clone());
                std::thread::spawn(move || loop {
                    let job = match receiver.lock() {
                        Ok(r) => r.recv(),
                        Err(_) => return,
                    };
                    let Ok((img, path)) = job else { return };
                    if failed.load(std::sync::atomic::Ordering::Acquire) {
                        continue;
                    }
                    if let Err(e) = save_frame_png(&img, &path) {
                        failed.store(true, std::sync::atomic::Ordering::Release);
                        if let Ok(mut slot) = error.lock() {
                            slot.get_or_insert(e);
                        }
                    }
                })
            })
            .collect();
        Self { sender: Some(sender), workers, error, failed }
    }

    /// The worker count for this machine: all cores but the one that drives the GPU, 1–8.
    pub fn default_workers() -> usize {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        cores.saturating_sub(1).clamp(1, 8)
    }

    fn take_error(&self) -> Result<()> {
        match self.error.lock().ok().and_then(|mut e| e.take()) {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Queues `img` for `path`; fails with the error of an earlier write, if one failed.
    pub fn write(&self, img: Frame, path: PathBuf) -> Result<()> {
        self.take_error()?;
        if self.failed.load(std::sync::atomic::Ordering::Acquire) {
            anyhow::bail!("an earlier PNG write failed");
        }
        if self.workers.is_empty() {
            return save_frame_png(&img, &path).inspect_err(|_| {
                self.failed.store(true, std::sync::atomic::Ordering::Release);
            });
        }
        let sender = self.sender.as_ref().context("the PNG writer has finished")?;
        sender.send((img, path)).ok().context("the PNG writer's threads have stopped")
    }

    /// Closes the queue and joins every worker; how many panicked.
    fn join(&mut self) -> usize {
        drop(self.sender.take());
        let joined = std::mem::take(&mut self.workers).into_iter().map(|w| w.join());
        joined.filter(Result::is_err).count()
    }

    /// Waits until every queued frame is written; the first error, if any.
    pub fn finish(mut self) -> Result<()> {
        let panicked = self.join();
        self.take_error()?;
        if panicked > 0 {
            anyhow::bail!("{panicked} PNG writer thread(s) panicked");
        }
        Ok(())
    }
}

impl Drop for PngWriter {
    fn drop(&mut self) {
        self.join();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use metasurf_gpu::compare::Image;

    fn image(k: u8) -> Image {
        let (width, height) = (7, 5);
        let rgba = (0..width * height * 4).map(|i| (i as u8).wrapping_mul(k)).collect();
        Image { width, height, rgba }
    }

    /// Every frame the workers write holds exactly the pixels it was given, with 0, 1 and 3
    /// workers, and a write that fails is reported, not lost.
    #[test]
    fn the_png_writer_writes_every_frame_and_reports_a_failure() {
        let dir = std::env::temp_dir().join(format!("metasurf-png-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        for workers in [0, 1, 3] {
            let w = PngWriter::new(workers);
            for k in 0..12u8 {
                w.write(Frame::Copied(image(k)), dir.join(format!("{workers}-{k}.png")))
                    .expect("queued");
            }
            w.finish().expect("written");
            for k in 0..12u8 {
                let path = dir.join(format!("{workers}-{k}.png"));
                let read = image::open(&path).expect("a PNG").to_rgba8();
                assert_eq!(read.into_raw(), image(k).rgba, "{}", path.display());
            }
        }
        let w = PngWriter::new(2);
        w.write(Frame::Copied(image(1)), dir.join("no-such-folder").join("x.png")).expect("queued");
        let e = w.finish().expect_err("the folder is missing").to_string();
        assert!(e.contains("no-such-folder"), "{e}");
        // After a failure nothing more is written: one worker, the failing frame first.
        let w = PngWriter::new(1);
        w.write(Frame::Copied(image(1)), dir.join("no-such-folder").join("y.png")).expect("queued");
        std::thread::sleep(std::time::Duration::from_millis(200));
        let later =
            (0..3).map(|k| w.write(Frame::Copied(image(k)), dir.join(format!("after-{k}.png"))));
        assert!(later.into_iter().any(|r| r.is_err()), "the failure is reported");
        // The error was reported by write; finish has nothing more to say.
        w.finish().expect("the error was reported once, by write");
        assert!((0..3).all(|k| !dir.join(format!("after-{k}.png")).exists()), "written after it");
        // Dropped without finish: the frames taken are written in full, none is left half done.
        let w = PngWriter::new(2);
        w.write(Frame::Copied(image(2)), dir.join("dropped.png")).expect("queued");
        drop(w);
        assert_eq!(
            image::open(dir.join("dropped.png")).expect("a PNG").to_rgba8().into_raw(),
            image(2).rgba
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
