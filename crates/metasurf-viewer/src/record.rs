//! Screenshots (PNG) and recordings (MP4 through ffmpeg) of the viewer's frames.
//!
//! How it works: a screenshot takes the next free name `metasurf-view-NNNN.png` in the chosen
//! folder. A recording starts ffmpeg reading raw RGBA frames of a fixed size from its standard
//! input at the viewer's nominal rate and writing H.264 (yuv420p, even sizes padded); each
//! frame's pixels are written to its pipe; stopping closes the pipe and waits for ffmpeg.

use crate::ViewerError;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// The first `metasurf-view-NNNN.<ext>` in `dir` that does not exist yet.
pub fn next_free(dir: &Path, ext: &str) -> PathBuf {
    (1u32..)
        .map(|k| dir.join(format!("metasurf-view-{k:04}.{ext}")))
        .find(|p| !p.exists())
        .unwrap_or_else(|| dir.join(format!("metasurf-view.{ext}")))
}

/// Writes RGBA8 rows as a PNG.
pub fn save_png(
    path: &Path,
    (width, height): (u32, u32),
    rgba: Vec<u8>,
) -> Result<(), ViewerError> {
    let image = metasurf_gpu::compare::Image { width, height, rgba };
    image.save_png(path).map_err(|e| ViewerError::File(path.to_path_buf(), e.to_string()))
}

/// A recording in progress.
#[derive(Debug)]
pub struct Recorder {
    pub path: PathBuf,
    pub size: (u32, u32),
    pub frames: u64,
    child: Child,
}

impl Recorder {
    /// Starts ffmpeg writing `path` from frames of `size` at `fps`.
    pub fn start(path: PathBuf, size: (u32, u32), fps: u32) -> Result<Self, ViewerError> {
        let child = Command::new("ffmpeg")
            .args(["-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgba", "-s"])
            .arg(format!("{}x{}", size.0, size.1))
            .args(["-r", &fps.to_string(), "-i", "-"])
            .args(["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p"])
            .arg(&path)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .spawn()
            .map_err(|e| {
                ViewerError::File(
                    path.clone(),
                    format!("starting ffmpeg ({e}): recording needs ffmpeg on the PATH"),
                )
            })?;
        Ok(Self { path, size, frames: 0, child })
    }

    /// Writes one frame (RGBA8 rows of the recording's size).
    pub fn push(&mut self, rgba: &[u8]) -> Result<(), ViewerError> {
        let written = match self.child.stdin.as_mut() {
            Some(stdin) => stdin.write_all(rgba).map_err(|e| e.to_string()),
            None => Err("its input is closed".into()),
        };
        written.map_err(|e| self.failed(&e))?;
        self.frames += 1;
        Ok(())
    }

    /// Closes ffmpeg's input and waits for it to write the file.
    pub fn finish(mut self) -> Result<PathBuf, ViewerError> {
        drop(self.child.stdin.take());
        let status = self.child.wait().map_err(|e| self.failed(&e.to_string()))?;
        if !status.success() {
            return Err(self.failed(&format!("ffmpeg exited with {status}")));
        }
        Ok(self.path)
    }

    fn failed(&self, why: &str) -> ViewerError {
        ViewerError::File(self.path.clone(), format!("recording: {why}"))
    }
}
