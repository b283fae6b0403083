//! Atoms played back from particle files, one file per frame (SPlisHSPlasH, splashsurf, partio
//! output read by [`crate::formats`]).
//!
//! How it works: [`FrameSequence::read`] reads every frame and sorts each by particle id where the
//! files carry one; [`FrameSequence::set_time`] interpolates between the two frames around t by a
//! cubic Hermite curve, so that the position and the velocity the surface particles see (Eq. 2's
//! F^q·q̇ and D_env) agree, or holds the earlier frame where the frames do not hold the same
//! particles.

use crate::atoms::Atoms;
use crate::scene::SceneError;

/// Atoms played back from files. Where every frame has the same particles (same count, and the
/// same ids if the files carry an `id` array), each atom follows the cubic Hermite curve through
/// its frame positions with the frame velocities as tangents, and its velocity is that curve's
/// derivative: position and velocity agree, and both are continuous across frames. The
/// tangents are the files' `velocity` arrays where every frame has one and they match the motion
/// between the frames at the playback rate (see [`velocities_match_motion`]), else differences of
/// the positions (central inside, second-order one-sided at the ends), which is exact for atoms
/// that move on parabolas, limited where an atom jumps after resting ([`limit_jump`]). Otherwise each frame is held for 1/fps with the file's `velocity`
/// array (or zero). After the last frame the atoms stay, at rest.
#[derive(Debug, Clone)]
pub struct FrameSequence {
    pub frames: Vec<Atoms>,
    pub frame_dt: f64,
    pub interpolate: bool,
    /// The Hermite tangent of every atom at every frame (interpolated sequences).
    pub tangents: Vec<Vec<glam::DVec3>>,
    /// The box framing the whole sequence, computed once (see [`Self::view_bounds`]).
    view_bounds: Option<(glam::DVec3, glam::DVec3)>,
    pub time: f64,
    pub atoms: Atoms,
}

impl FrameSequence {
    /// Reads every frame of `paths` (see [`Self::read_within`]) within 80 % of the memory
    /// the system says is available.
    pub fn read(paths: &[std::path::PathBuf], fps: f64) -> Result<Self, SceneError> {
        let budget = crate::sim::available_memory().map(|a| a / 10 * 8);
        Self::read_within(paths, fps, budget)
    }

    /// Reads every frame of `paths`. The files are read and decoded in parallel (rayon), as
    /// many at a time as there are threads; an error is that of the first bad file in `paths`'
    /// order, so it does not depend on the scheduling. Every frame is held in memory (with its
    /// tangents and ids, [`BYTES_PER_FRAME_ATOM`] per atom): once the frames read so far need
    /// more than `budget` bytes, the read stops with an error that names the file and the
    /// sizes, before the next files are decoded (`None`: no limit).
    pub fn read_within(
        paths: &[std::path::PathBuf],
        fps: f64,
        budget: Option<u64>,
    ) -> Result<Self, SceneError> {
        use rayon::prelude::*;
        let mut frames = Vec::with_capacity(paths.len());
        let mut ids = Vec::with_capacity(paths.len());
        let mut file_velocities = true;
        let mut bytes = 0u64;
        for chunk in paths.chunks(rayon::current_num_threads().max(1)) {
            let read: Vec<Result<Frame, SceneError>> =
                chunk.par_iter().map(|p| read_frame(p)).collect();
            for (path, r) in chunk.iter().zip(read) {
                let f = r?;
                bytes = bytes.saturating_add(f.atoms.len() as u64 * BYTES_PER_FRAME_ATOM);
                if let Some(budget) = budget.filter(|b| bytes > *b) {
                    use crate::sim::gib;
                    return Err(SceneError::Invalid {
                        origin: path.display().to_string(),
                        message: format!(
                            "frame {} of {}: the frames read so far need about {:.2} GiB of \
                             memory, more than the {:.2} GiB this run may use (every frame is \
                             held): give fewer files",
                            frames.len() + 1,
                            paths.len(),
                            gib(bytes),
                            gib(budget)
                        ),
                    });
                }
                file_velocities &= f.file_velocities;
                frames.push(f.atoms);
                ids.push(f.ids);
            }
        }
        let n = frames[0].len();
        let interpolate = frames.iter().all(|f| f.len() == n) && ids.iter().all(|i| *i == ids[0]);
        let file_velocities =
            file_velocities && interpolate && velocities_match_motion(&frames, 1.0 / fps);
        Ok(Self::from_frames(frames, fps, interpolate, file_velocities))
    }

    /// A sequence of `frames` at `fps`; `interpolate`: every frame holds the same atoms in the
    /// same order; `file_velocities`: their `vel` are the tangents (else differences are).
    pub fn from_frames(
        frames: Vec<Atoms>,
        fps: f64,
        interpolate: bool,
        file_velocities: bool,
    ) -> Self {
        let frame_dt = 1.0 / fps;
        let tangents = match (interpolate, file_velocities) {
            (false, _) => Vec::new(),
            (true, true) => frames.iter().map(|f| f.vel.clone()).collect(),
            (true, false) => difference_tangents(&frames, frame_dt),
        };
        let view_bounds = central_bounds(&frames, 0.01);
        let mut s = Self {
            frames,
            frame_dt,
            interpolate,
            tangents,
            view_bounds,
            time: 0.0,
            atoms: Atoms::default(),
        };
        s.set_time(0.0);
        s
    }

    /// The box holding the central 98 % of the atoms along each axis over every frame: a framing
    /// of the whole sequence that stray splash atoms do not stretch (None without atoms).
    /// Computed once, when the sequence is made.
    pub fn view_bounds(&self) -> Option<(glam::DVec3, glam::DVec3)> {
        self.view_bounds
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
            let s = x - k as f64;
            let d = self.frame_dt;
            let (p0, p1) = (&self.frames[k].pos, &self.frames[k + 1].pos);
            let (v0, v1) = (&self.tangents[k], &self.tangents[k + 1]);
            // The cubic Hermite basis at s ∈ [0, 1] and its derivative (per frame interval).
            let (s2, s3) = (s * s, s * s * s);
            let h = [2.0 * s3 - 3.0 * s2 + 1.0, s3 - 2.0 * s2 + s, -2.0 * s3 + 3.0 * s2, s3 - s2];
            let dh = [
                6.0 * s2 - 6.0 * s,
                3.0 * s2 - 4.0 * s + 1.0,
                -6.0 * s2 + 6.0 * s,
                3.0 * s2 - 2.0 * s,
            ];
            // On all cores: a frame loop's CPU work per step (each atom on its own, so the
            // result does not depend on the threads).
            use rayon::prelude::*;
            let n = p0.len();
            self.atoms.pos = (0..n)
                .into_par_iter()
                .map(|i| p0[i] * h[0] + v0[i] * (d * h[1]) + p1[i] * h[2] + v1[i] * (d * h[3]))
                .collect();
            self.atoms.vel = (0..n)
                .into_par_iter()
                .map(|i| (p0[i] * dh[0] + p1[i] * dh[2]) / d + v0[i] * dh[1] + v1[i] * dh[3])
                .collect();
        } else {
            self.atoms = self.frames[k].clone();
        }
    }
}

/// The box holding the central `1 − 2q` of the atoms along each axis over the frames (every 16th
/// frame and the last, up to 20,000 atoms of each, for speed); None without finite atoms.
fn central_bounds(frames: &[Atoms], q: f64) -> Option<(glam::DVec3, glam::DVec3)> {
    let mut axes: [Vec<f64>; 3] = Default::default();
    let step = (frames.len() / 16).max(1);
    for f in frames.iter().step_by(step).chain(frames.last()) {
        for p in f.pos.iter().step_by((f.len() / 20_000).max(1)).filter(|p| p.is_finite()) {
            for (a, v) in axes.iter_mut().zip([p.x, p.y, p.z]) {
                a.push(v);
            }
        }
    }
    let mut out = [(0.0, 0.0); 3];
    for (o, a) in out.iter_mut().zip(axes.iter_mut()) {
        if a.is_empty() {
            return None;
        }
        a.sort_by(f64::total_cmp);
        let at = |x: f64| a[((a.len() - 1) as f64 * x).round() as usize];
        *o = (at(q), at(1.0 - q));
    }
    Some((
        glam::DVec3::new(out[0].0, out[1].0, out[2].0),
        glam::DVec3::new(out[0].1, out[1].1, out[2].1),
    ))
}

/// Host bytes a sequence holds per atom and frame: position and velocity (f64), the Hermite
/// tangent, and the id.
pub const BYTES_PER_FRAME_ATOM: u64 = 3 * 24 + 8;

/// One file of a sequence, as [`FrameSequence::read`] takes it.
struct Frame {
    /// Sorted by id where the file has ids.
    atoms: Atoms,
    /// The file's ids, sorted and deduplicated.
    ids: Option<Vec<u64>>,
    /// Whether the file has a velocity array.
    file_velocities: bool,
}

/// Reads one frame: refuses an empty one and non-finite velocities, and sorts by id so that
/// particle k is the same particle in every frame.
fn read_frame(p: &std::path::Path) -> Result<Frame, SceneError> {
    let f = crate::formats::read(p)?;
    let invalid =
        |message: String| SceneError::Invalid { origin: p.display().to_string(), message };
    if f.positions.is_empty() {
        // The surface would lose every particle for good: refused, not played.
        return Err(invalid("the frame holds no particles".into()));
    }
    if let Some(k) = f.velocities().and_then(|v| v.iter().position(|v| !v.is_finite())) {
        return Err(invalid(format!("point {k}: the velocity is not finite")));
    }
    let file_velocities = f.velocities().is_some();
    let vel = f.velocities().unwrap_or_else(|| vec![glam::DVec3::ZERO; f.positions.len()]);
    let mut atoms = Atoms { pos: f.positions.clone(), vel };
    let ids = f.ids().map(|id| {
        let mut order: Vec<usize> = (0..id.len()).collect();
        order.sort_by_key(|&k| id[k]);
        atoms.pos = order.iter().map(|&k| atoms.pos[k]).collect();
        atoms.vel = order.iter().map(|&k| atoms.vel[k]).collect();
        let mut sorted: Vec<u64> = order.iter().map(|&k| id[k]).collect();
        sorted.dedup();
        sorted
    });
    Ok(Frame { atoms, ids, file_velocities })
}

/// Whether the files' velocities describe the motion between the frames at this playback rate:
/// the median over atoms and frame pairs of |v_file · Δt| / |Δx| (the mean of the two frames'
/// velocities against the difference) lies within [0.67, 1.5]. A sequence played at a rate it was
/// not written at (every fifth frame, a wrong --fps) fails this, and its tangents then come from
/// the positions, which always agree with the playback.
fn velocities_match_motion(frames: &[Atoms], dt: f64) -> bool {
    let mut ratios: Vec<f64> = Vec::new();
    for w in frames.windows(2) {
        for i in (0..w[0].len()).step_by((w[0].len() / 2000).max(1)) {
            let dx = w[1].pos[i] - w[0].pos[i];
            let v = (w[0].vel[i] + w[1].vel[i]) * (0.5 * dt);
            if dx.length() > 0.0 && v.is_finite() {
                ratios.push(v.length() / dx.length());
            }
        }
    }
    if ratios.is_empty() {
        return false;
    }
    let k = ratios.len() / 2;
    let (_, median, _) = ratios.select_nth_unstable_by(k, f64::total_cmp);
    (0.67..=1.5).contains(median)
}

/// Tangents from the positions alone: central differences inside, second-order one-sided ones
/// at the ends (three frames or more; with two, the difference of the two), so that atoms moving
/// on parabolas are interpolated exactly; then [`limit_jump`].
fn difference_tangents(frames: &[Atoms], dt: f64) -> Vec<Vec<glam::DVec3>> {
    let m = frames.len();
    let p = |k: usize| &frames[k].pos;
    // The secant of segment k (frames k and k + 1) for atom i.
    let secant = |k: usize, i: usize| (p(k + 1)[i] - p(k)[i]) / dt;
    (0..m)
        .map(|k| {
            (0..p(k).len())
                .map(|i| match (k, m) {
                    (_, 1) => glam::DVec3::ZERO,
                    (_, 2) => secant(0, i),
                    (0, _) => limit_jump(
                        (-3.0 * p(0)[i] + 4.0 * p(1)[i] - p(2)[i]) / (2.0 * dt),
                        secant(0, i),
                        secant(1, i),
                    ),
                    (k, m) if k == m - 1 => limit_jump(
                        (3.0 * p(k)[i] - 4.0 * p(k - 1)[i] + p(k - 2)[i]) / (2.0 * dt),
                        secant(k - 1, i),
                        secant(k - 2, i),
                    ),
                    (k, _) => limit_jump(
                        (p(k + 1)[i] - p(k - 1)[i]) / (2.0 * dt),
                        secant(k - 1, i),
                        secant(k, i),
                    ),
                })
                .collect()
        })
        .collect()
}

/// A tangent no longer than three times the shorter of the two secants it was made from: the
/// Fritsch–Carlson monotonicity bound (1980), on the vector's length. Where an atom rests on
/// one side of a frame and jumps on the other (a sequence with a frame moved, a cut, a
/// teleport), the central difference would give it half the jump's speed at the frame, so the
/// Hermite curve would swing it away and back during the resting segment and arrive moving;
/// limited, it rests until the jump, which then runs from rest to rest. Where the two secants
/// are within a factor of three of the central difference (smooth motion, a parabola away from
/// its apex), the tangent is unchanged.
fn limit_jump(m: glam::DVec3, a: glam::DVec3, b: glam::DVec3) -> glam::DVec3 {
    let bound = 3.0 * a.length().min(b.length());
    let len = m.length();
    if len > bound {
        m * (bound / len)
    } else {
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    /// Atoms on p(t) = a + b t + c t² + e t³, sampled at 25 fps.
    fn path(i: usize, t: f64, cubic: bool) -> (DVec3, DVec3) {
        let a = DVec3::new(i as f64, 0.5, -0.2);
        let (b, c) = (DVec3::new(1.5, -0.3, 0.7 * i as f64), DVec3::new(0.0, -4.905, 1.0));
        let e = if cubic { DVec3::new(2.0, 0.5, -1.0) } else { DVec3::ZERO };
        (a + b * t + c * t * t + e * t * t * t, b + c * (2.0 * t) + e * (3.0 * t * t))
    }

    fn frames(cubic: bool, with_velocity: bool) -> Vec<Atoms> {
        (0..5)
            .map(|k| {
                let t = k as f64 / 25.0;
                let (pos, vel): (Vec<_>, Vec<_>) = (0..3).map(|i| path(i, t, cubic)).unzip();
                Atoms { pos, vel: if with_velocity { vel } else { vec![DVec3::ZERO; 3] } }
            })
            .collect()
    }

    fn check(seq: &mut FrameSequence, cubic: bool) {
        for t in [0.0, 0.013, 0.04, 0.0555, 0.1, 0.1399] {
            seq.set_time(t);
            for i in 0..3 {
                let (p, v) = path(i, t, cubic);
                assert!(
                    (seq.atoms.pos[i] - p).length() < 1e-12,
                    "t {t}: {} vs {p}",
                    seq.atoms.pos[i]
                );
                assert!(
                    (seq.atoms.vel[i] - v).length() < 1e-10,
                    "t {t}: {} vs {v}",
                    seq.atoms.vel[i]
                );
            }
        }
    }

    /// With the files' velocities as tangents, cubic Hermite reproduces cubic paths exactly:
    /// positions and velocities agree at every time, not only at the frames.
    #[test]
    fn hermite_frames_with_velocities_follow_a_cubic_path_exactly() {
        check(&mut FrameSequence::from_frames(frames(true, true), 25.0, true, true), true);
    }

    /// Without velocities, the difference tangents are exact for parabolas (a falling atom).
    #[test]
    fn hermite_frames_without_velocities_follow_a_parabola_exactly() {
        check(&mut FrameSequence::from_frames(frames(false, false), 25.0, true, false), false);
    }

    /// An atom at rest for two frames, then 5 m along x in one, then at rest: it rests until the
    /// jump, runs it from rest to rest without overshooting, and rests after. The central
    /// difference alone would give it 62.5 m/s at the frames around the jump, and swing it
    /// 0.37 m back during the resting frame.
    #[test]
    fn an_atom_that_jumps_rests_until_the_jump_and_does_not_overshoot() {
        let at = |x: f64| Atoms { pos: vec![DVec3::new(x, 1.0, 2.0)], vel: vec![DVec3::ZERO] };
        let frames = vec![at(0.0), at(0.0), at(5.0), at(5.0), at(5.0)];
        let mut seq = FrameSequence::from_frames(frames, 25.0, true, false);
        for k in 0..=40 {
            let t = k as f64 * 0.004;
            seq.set_time(t);
            let (x, v) = (seq.atoms.pos[0], seq.atoms.vel[0]);
            assert!(x.is_finite() && (x.y - 1.0).abs() < 1e-12 && (x.z - 2.0).abs() < 1e-12);
            assert!((-1e-12..=5.0 + 1e-12).contains(&x.x), "t {t}: x {}", x.x);
            if !(0.04..=0.08).contains(&t) {
                let rest = if t < 0.04 { 0.0 } else { 5.0 };
                assert!((x.x - rest).abs() < 1e-12 && v.length() < 1e-9, "t {t}: {x}, {v}");
            }
        }
        // From rest to rest: half way at the middle, at 1.5 times the mean speed there.
        seq.set_time(0.06);
        assert!(
            (seq.atoms.pos[0].x - 2.5).abs() < 1e-9 && (seq.atoms.vel[0].x - 187.5).abs() < 1e-6
        );
    }
}
