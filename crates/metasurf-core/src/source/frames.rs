//! Atoms played back from particle files, one file per frame (SPlisHSPlasH, splashsurf, partio
//! output read by [`crate::formats`]).
//!
//! How it works: [`FrameSequence::read`] reads every frame and sorts each by particle id where the
//! files carry one; [`FrameSequence::set_time`] interpolates between the two frames around t, or
//! holds the earlier one where the frames do not hold the same particles.

use crate::atoms::Atoms;
use crate::scene::SceneError;

/// Atoms played back from files. Where every frame has the same particles (same count, and the
/// same ids if the files carry an `id` array), positions are interpolated linearly between frames
/// and the velocity is the frame-to-frame difference, so F^q·q̇ and D_env see the motion the
/// surface actually makes; otherwise each frame is held for 1/fps with the file's `velocity`
/// array (or zero). After the last frame the atoms stay, at rest.
#[derive(Debug, Clone)]
pub struct FrameSequence {
    pub frames: Vec<Atoms>,
    pub frame_dt: f64,
    pub interpolate: bool,
    pub time: f64,
    pub atoms: Atoms,
}

impl FrameSequence {
    pub fn read(paths: &[std::path::PathBuf], fps: f64) -> Result<Self, SceneError> {
        let mut frames = Vec::new();
        let mut ids = Vec::new();
        for p in paths {
            let f = crate::formats::read(p)?;
            let vel = f.velocities().unwrap_or_else(|| vec![glam::DVec3::ZERO; f.positions.len()]);
            let mut atoms = Atoms { pos: f.positions.clone(), vel };
            // Sort by id so that particle k is the same particle in every frame.
            if let Some(id) = f.ids() {
                let mut order: Vec<usize> = (0..id.len()).collect();
                order.sort_by_key(|&k| id[k]);
                atoms.pos = order.iter().map(|&k| atoms.pos[k]).collect();
                atoms.vel = order.iter().map(|&k| atoms.vel[k]).collect();
                let mut sorted: Vec<u64> = order.iter().map(|&k| id[k]).collect();
                sorted.dedup();
                ids.push(Some(sorted));
            } else {
                ids.push(None);
            }
            frames.push(atoms);
        }
        let n = frames[0].len();
        let interpolate = frames.iter().all(|f| f.len() == n) && ids.iter().all(|i| *i == ids[0]);
        let mut s =
            Self { frames, frame_dt: 1.0 / fps, interpolate, time: 0.0, atoms: Atoms::default() };
        s.set_time(0.0);
        Ok(s)
    }

    /// Simulated length of the sequence.
    pub fn duration(&self) -> f64 {
        (self.frames.len() - 1) as f64 * self.frame_dt
    }

    pub fn set_time(&mut self, t: f64) {
        self.time = t;
        let last = self.frames.len() - 1;
        let x = (t / self.frame_dt).max(0.0);
        let k = (x.floor() as usize).min(last);
        if k == last {
            self.atoms = self.frames[last].clone();
            self.atoms.vel.iter_mut().for_each(|v| *v = glam::DVec3::ZERO);
        } else if self.interpolate {
            let a = x - k as f64;
            let (p, q) = (&self.frames[k].pos, &self.frames[k + 1].pos);
            self.atoms.pos = p.iter().zip(q).map(|(p, q)| *p + (*q - *p) * a).collect();
            self.atoms.vel = p.iter().zip(q).map(|(p, q)| (*q - *p) / self.frame_dt).collect();
        } else {
            self.atoms = self.frames[k].clone();
        }
    }
}
