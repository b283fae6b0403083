//! Atoms played back from particle files, one file per frame (SPlisHSPlasH, splashsurf, partio
//! output read by [`crate::formats`]).
//!
//! How it works: [`FrameSequence::read`] samples the sequence (the framing box, whether the
//! files' velocities match the motion) and decodes the first frames; playback then streams:
//! [`FrameSequence::set_time`] keeps the four frames around t (the Hermite tangents need a
//! frame on either side of the segment) and, on a worker thread, decodes the next ones while
//! the GPU works, so a sequence of any length holds only a window of frames in memory. Between
//! two frames of the same particles (same count, and the same ids where the files carry them;
//! each frame is sorted by id) it interpolates by a cubic Hermite curve, so that the position
//! and the velocity the surface particles see (Eq. 2's F^q·q̇ and D_env) agree; between frames
//! of different particles it holds the earlier frame.

use crate::atoms::Atoms;
use crate::scene::{SceneError, Units};
use glam::DVec3;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{mpsc, Arc};

/// A check every frame passes when it is decoded (the scene's: no frame so spread that the
/// metrics' grid would be huge); its error names the file.
pub type FrameCheck = Arc<dyn Fn(&Path, &Atoms) -> Result<(), SceneError> + Send + Sync>;

/// A frame decoded on the worker thread: its index and what decoding it gave.
type Decoded = (usize, Result<Frame, SceneError>);

/// Atoms played back from files. Between two frames of the same particles each atom follows
/// the cubic Hermite curve through its frame positions with the frame velocities as tangents,
/// and its velocity is that curve's derivative: position and velocity agree, and both are
/// continuous across frames. The tangents are the files' `velocity` arrays where the frames
/// have one and the sampled frame pairs say they match the motion at the playback rate (see
/// [`velocities_match_motion`]), else differences of the positions over the neighbouring frames
/// of the same particles (central inside, second-order one-sided at the ends of such a run),
/// which is exact for atoms that move on parabolas, limited where an atom jumps after resting
/// ([`limit_jump`]). Where the next frame holds other particles, the frame is held for 1/fps
/// with the file's `velocity` array (or zero). After the last frame the atoms stay, at rest.
///
/// Frames are decoded on demand and ahead of playback (see the module docs): [`Self::window`]
/// of them at most are held at once.
pub struct FrameSequence {
    paths: Arc<Vec<PathBuf>>,
    /// The files' coordinates in the scene's (applied as each frame is decoded).
    units: Units,
    pub frame_dt: f64,
    /// Whether the files' velocities are the tangents (where a frame has them).
    file_velocities: bool,
    check: Option<FrameCheck>,
    /// Decoded frames by index: those around the current time and those decoded ahead.
    cache: BTreeMap<usize, Arc<Frame>>,
    /// The frames a worker thread is decoding ahead, and where its results arrive.
    ahead: Option<(Vec<usize>, mpsc::Receiver<Decoded>)>,
    /// Frames decoded ahead that failed, with their errors (reported when needed).
    failed: BTreeMap<usize, SceneError>,
    /// Every frame is held (made by [`Self::from_frames`]): nothing is decoded or dropped.
    in_memory: bool,
    /// Frames decoded ahead of the four in use.
    lookahead: usize,
    budget: Option<u64>,
    /// The box framing the whole sequence, computed once (see [`Self::view_bounds`]).
    view_bounds: Option<(DVec3, DVec3)>,
    pub time: f64,
    pub atoms: Atoms,
    /// The segment (frame k to k + 1) that [`Self::time`] is in, with its curves, made once
    /// per segment, not per step: None where frame k is held (or is the last).
    segment: Option<(usize, Option<Arc<Curves>>)>,
    /// Counts the moves onto a frame of other particles than the last frame's (see
    /// [`Self::particle_set`]).
    set: u64,
}

/// The Hermite curves of one segment from frame k: the end positions (frame k + 1's, or its
/// particles matched to frame k's by id) and the tangents at both ends.
struct Curves {
    p1: Vec<DVec3>,
    v0: Vec<DVec3>,
    v1: Vec<DVec3>,
}

impl std::fmt::Debug for FrameSequence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrameSequence")
            .field("frames", &self.paths.len())
            .field("frame_dt", &self.frame_dt)
            .field("file_velocities", &self.file_velocities)
            .field("cached", &self.cache.keys().collect::<Vec<_>>())
            .field("time", &self.time)
            .finish()
    }
}

/// A copy plays from the same time; it shares the decoded frames, not the decoding ahead.
impl Clone for FrameSequence {
    fn clone(&self) -> Self {
        Self {
            paths: self.paths.clone(),
            units: self.units,
            frame_dt: self.frame_dt,
            file_velocities: self.file_velocities,
            check: self.check.clone(),
            cache: self.cache.clone(),
            ahead: None,
            failed: BTreeMap::new(),
            in_memory: self.in_memory,
            lookahead: self.lookahead,
            budget: self.budget,
            view_bounds: self.view_bounds,
            time: self.time,
            atoms: self.atoms.clone(),
            segment: self.segment.clone(),
            set: self.set,
        }
    }
}

impl FrameSequence {
    /// Opens `paths` (see [`Self::read_within`]) with 80 % of the memory the system says is
    /// available for the frames held at once.
    pub fn read(
        paths: &[PathBuf],
        fps: f64,
        units: Units,
        check: Option<FrameCheck>,
    ) -> Result<Self, SceneError> {
        let budget = crate::sim::available_memory().map(|a| a / 10 * 8);
        Self::read_within(paths, fps, units, budget, check)
    }

    /// Opens `paths`: decodes the first [`Self::window`] frames and a sample of the others
    /// (every 16th frame and the last for the framing box; up to 8 frame pairs, spread over the
    /// sequence, for the velocity test), in parallel (rayon), each file once (a sampled frame
    /// of the window is not decoded again); every decoded frame passes `check`. An error is that
    /// of the first bad file in `paths`' order within the window, then within the sample, so it
    /// does not depend on the scheduling; a later bad file stops playback when it is decoded,
    /// with its name. The frames held at once (with their tangents and ids,
    /// [`BYTES_PER_FRAME_ATOM`] per atom) may need at most `budget` bytes (`None`: no limit):
    /// past it, an error names the file and the sizes, before the next files are decoded.
    pub fn read_within(
        paths: &[PathBuf],
        fps: f64,
        units: Units,
        budget: Option<u64>,
        check: Option<FrameCheck>,
    ) -> Result<Self, SceneError> {
        use rayon::prelude::*;
        if paths.is_empty() {
            return Err(SceneError::Invalid {
                origin: "--input".into(),
                message: "no files given".into(),
            });
        }
        let m = paths.len();
        let mut seq = Self {
            paths: Arc::new(paths.to_vec()),
            units,
            frame_dt: 1.0 / fps,
            file_velocities: false,
            check,
            cache: BTreeMap::new(),
            ahead: None,
            failed: BTreeMap::new(),
            in_memory: false,
            lookahead: rayon::current_num_threads().max(4),
            budget,
            view_bounds: None,
            time: 0.0,
            atoms: Atoms::default(),
            segment: None,
            set: 0,
        };
        seq.load((0..seq.window().min(m)).collect())?;
        // A sampled frame: the one held, or decoded for the sample alone (and dropped).
        let threads = rayon::current_num_threads().max(1);
        let frame = |k: usize| -> Result<Arc<Frame>, SceneError> {
            match seq.cache.get(&k) {
                Some(f) => Ok(f.clone()),
                None => read_frame(&seq.paths[k], seq.units, seq.check.as_ref()).map(Arc::new),
            }
        };
        // The framing box from a sample of frames (up to 20,000 atoms of each).
        let step = (m / 16).max(1);
        let mut boxed: Vec<usize> = (0..m).step_by(step).collect();
        if boxed.last() != Some(&(m - 1)) {
            boxed.push(m - 1);
        }
        let mut sample: Vec<DVec3> = Vec::new();
        for chunk in boxed.chunks(threads) {
            let got: Vec<Result<Vec<DVec3>, SceneError>> = chunk
                .par_iter()
                .map(|&k| {
                    let f = frame(k)?;
                    let every = (f.atoms.len() / 20_000).max(1);
                    Ok(f.atoms.pos.iter().step_by(every).copied().collect())
                })
                .collect();
            for g in got {
                sample.extend(g?);
            }
        }
        // The velocity test over up to 8 pairs of frames of the same particles (pairs of other
        // particles say nothing of the velocities and are passed over).
        let pairs: Vec<usize> = if m < 2 {
            Vec::new()
        } else {
            let n = (m - 1).min(8);
            let mut v: Vec<usize> = (0..n).map(|j| j * (m - 2) / (n - 1).max(1)).collect();
            v.dedup();
            v
        };
        let mut ratios = Vec::new();
        let mut with_velocities = !pairs.is_empty();
        for chunk in pairs.chunks(threads) {
            // Per pair: whether both files have velocities, and the ratios where they match.
            type Pair = Result<(bool, Option<Vec<f64>>), SceneError>;
            let got: Vec<Pair> = chunk
                .par_iter()
                .map(|&j| {
                    let (a, b) = (frame(j)?, frame(j + 1)?);
                    let has = a.file_velocities && b.file_velocities;
                    let same = a
                        .matched(&b, 1.0 / fps)
                        .or_else(|| a.same_particles(&b).then(|| b.atoms.clone()));
                    Ok((has, same.filter(|_| has).map(|b| motion_ratios(&a.atoms, &b, 1.0 / fps))))
                })
                .collect();
            for g in got {
                let (has, r) = g?;
                with_velocities &= has;
                ratios.extend(r.unwrap_or_default());
            }
        }
        seq.view_bounds = central_bounds(&sample, 0.01);
        seq.file_velocities = with_velocities && velocities_match_motion(&mut ratios);
        seq.set_time(0.0)?;
        Ok(seq)
    }

    /// A sequence of `frames` at `fps`, all held (nothing is read from files): frames of the
    /// same count are taken as the same particles in the same order; `file_velocities`: their
    /// `vel` are the tangents (else differences are).
    pub fn from_frames(frames: Vec<Atoms>, fps: f64, file_velocities: bool) -> Self {
        let frames =
            frames.into_iter().map(|atoms| Frame { atoms, ids: None, file_velocities }).collect();
        Self::from_decoded(frames, fps, file_velocities)
    }

    fn from_decoded(frames: Vec<Frame>, fps: f64, file_velocities: bool) -> Self {
        let mut sample = Vec::new();
        for f in &frames {
            sample.extend_from_slice(&f.atoms.pos);
        }
        let paths = (0..frames.len()).map(|k| PathBuf::from(format!("frame {k}"))).collect();
        let cache = frames.into_iter().enumerate().map(|(k, f)| (k, Arc::new(f))).collect();
        let mut seq = Self {
            paths: Arc::new(paths),
            units: Units::IDENTITY,
            frame_dt: 1.0 / fps,
            file_velocities,
            check: None,
            cache,
            ahead: None,
            failed: BTreeMap::new(),
            in_memory: true,
            lookahead: 4,
            budget: None,
            view_bounds: central_bounds(&sample, 0.01),
            time: 0.0,
            atoms: Atoms::default(),
            segment: None,
            set: 0,
        };
        seq.set_time(0.0).expect("every frame is held");
        seq
    }

    /// The number of frames held at most: the four around the current time and those decoded
    /// ahead (as many as there are threads, at least 4).
    pub fn window(&self) -> usize {
        4 + self.lookahead
    }

    /// The frames decoded and held now (at most [`Self::window`], bar a seek's).
    pub fn held(&self) -> usize {
        self.cache.len()
    }

    /// Whether the files' velocities are the Hermite tangents (where a frame has them), as
    /// the velocity test on the sampled pairs decided.
    pub fn file_velocities(&self) -> bool {
        self.file_velocities
    }

    /// The number of frames (files).
    pub fn len(&self) -> usize {
        self.paths.len()
    }

    /// Never: a sequence has at least one frame.
    pub fn is_empty(&self) -> bool {
        self.paths.is_empty()
    }

    /// The atoms of frame `k` as the file holds them (sorted by id where it has ids).
    pub fn frame(&mut self, k: usize) -> Result<Atoms, SceneError> {
        if !self.cache.contains_key(&k) {
            self.load(vec![k])?;
        }
        Ok(self.cache[&k].atoms.clone())
    }

    /// The box holding the central 98 % of the atoms along each axis over a sample of the
    /// frames (every 16th and the last): a framing of the whole sequence that stray splash atoms
    /// do not stretch (None without atoms). Computed once, when the sequence is opened.
    pub fn view_bounds(&self) -> Option<(DVec3, DVec3)> {
        self.view_bounds
    }

    /// Simulated length of the sequence.
    pub fn duration(&self) -> f64 {
        (self.paths.len() - 1) as f64 * self.frame_dt
    }

    /// Decodes the frames `ks` that are not held (in parallel) and holds them; the budget is
    /// checked in index order.
    fn load(&mut self, mut ks: Vec<usize>) -> Result<(), SceneError> {
        use rayon::prelude::*;
        ks.retain(|k| !self.cache.contains_key(k));
        // Those the worker thread decodes already: wait for it.
        if let Some((todo, _)) = &self.ahead {
            if ks.iter().any(|k| todo.contains(k)) {
                self.collect_ahead(true)?;
                ks.retain(|k| !self.cache.contains_key(k));
            }
        }
        if let Some(e) = ks.iter().find_map(|k| self.failed.remove(k)) {
            return Err(e);
        }
        let (check, units) = (self.check.as_ref(), self.units);
        let read: Vec<(usize, Result<Frame, SceneError>)> =
            ks.par_iter().map(|&k| (k, read_frame(&self.paths[k], units, check))).collect();
        for (k, f) in read {
            self.hold(k, f?)?;
        }
        Ok(())
    }

    /// Holds frame `k`, unless the frames held would then need more than the budget.
    fn hold(&mut self, k: usize, f: Frame) -> Result<(), SceneError> {
        let held: u64 = self.cache.values().map(|f| f.bytes()).sum::<u64>() + f.bytes();
        if let Some(budget) = self.budget.filter(|b| held > *b) {
            use crate::sim::gib;
            return Err(SceneError::Invalid {
                origin: self.paths[k].display().to_string(),
                message: format!(
                    "frame {} of {}: the {} frames held at once would need about {:.2} GiB of \
                     memory, more than the {:.2} GiB this run may use: give files of fewer \
                     particles",
                    k + 1,
                    self.paths.len(),
                    self.cache.len() + 1,
                    gib(held),
                    gib(budget)
                ),
            });
        }
        self.cache.insert(k, Arc::new(f));
        Ok(())
    }

    /// Takes what the worker thread has decoded so far (all it was asked for, waiting, with
    /// `wait`). A frame it could not decode is remembered, and its error reported when the
    /// frame is needed.
    fn collect_ahead(&mut self, wait: bool) -> Result<(), SceneError> {
        let Some((mut todo, rx)) = self.ahead.take() else {
            return Ok(());
        };
        while !todo.is_empty() {
            let r = if wait { rx.recv().ok() } else { rx.try_recv().ok() };
            let Some((k, f)) = r else { break };
            todo.retain(|&j| j != k);
            match f {
                Ok(f) => self.hold(k, f)?,
                Err(e) => {
                    self.failed.insert(k, e);
                }
            }
        }
        if !todo.is_empty() && !wait {
            self.ahead = Some((todo, rx));
        }
        Ok(())
    }

    /// Starts decoding, on a worker thread, the frames after `k + 2` within the look-ahead
    /// that are not held, unless a decode ahead is under way.
    fn decode_ahead(&mut self, k: usize) {
        if self.ahead.is_some() || self.in_memory {
            return;
        }
        let m = self.paths.len();
        let todo: Vec<usize> = ((k + 3).min(m)..(k + 3 + self.lookahead).min(m))
            .filter(|j| !self.cache.contains_key(j) && !self.failed.contains_key(j))
            .collect();
        if todo.is_empty() {
            return;
        }
        let (tx, rx) = mpsc::channel();
        let (paths, check, list) = (self.paths.clone(), self.check.clone(), todo.clone());
        let units = self.units;
        std::thread::spawn(move || {
            use rayon::prelude::*;
            list.par_iter().for_each_with(tx, |tx, &j| {
                // The receiver may be gone (the sequence dropped or moved on): nothing to do.
                let _ = tx.send((j, read_frame(&paths[j], units, check.as_ref())));
            });
        });
        self.ahead = Some((todo, rx));
    }

    /// The Hermite tangent of every atom at frame `k` (its frames around held).
    fn tangent(&self, k: usize) -> Vec<DVec3> {
        let f = &self.cache[&k];
        if self.file_velocities && f.file_velocities {
            return f.atoms.vel.clone();
        }
        let m = self.paths.len();
        let dt = self.frame_dt;
        let same = |a: usize, b: usize| self.cache[&a].same_particles(&self.cache[&b]);
        let p = |j: usize| &self.cache[&j].atoms.pos;
        let prev = k >= 1 && same(k - 1, k);
        let next = k + 1 < m && same(k, k + 1);
        let prev2 = prev && k >= 2 && self.cache.contains_key(&(k - 2)) && same(k - 2, k - 1);
        let next2 = next && k + 2 < m && self.cache.contains_key(&(k + 2)) && same(k + 1, k + 2);
        // The secant of segment j (frames j and j + 1) for atom i.
        let secant = |j: usize, i: usize| (p(j + 1)[i] - p(j)[i]) / dt;
        (0..f.atoms.len())
            .map(|i| match (prev, next) {
                (true, true) => limit_jump(
                    (p(k + 1)[i] - p(k - 1)[i]) / (2.0 * dt),
                    secant(k - 1, i),
                    secant(k, i),
                ),
                (false, true) if next2 => limit_jump(
                    (-3.0 * p(k)[i] + 4.0 * p(k + 1)[i] - p(k + 2)[i]) / (2.0 * dt),
                    secant(k, i),
                    secant(k + 1, i),
                ),
                (false, true) => secant(k, i),
                (true, false) if prev2 => limit_jump(
                    (3.0 * p(k)[i] - 4.0 * p(k - 1)[i] + p(k - 2)[i]) / (2.0 * dt),
                    secant(k - 1, i),
                    secant(k - 2, i),
                ),
                (true, false) => secant(k - 1, i),
                (false, false) => DVec3::ZERO,
            })
            .collect()
    }

    /// Which set of particles the atoms are: it changes where playback moves onto a frame of
    /// other particles than the last one's (particles emitted or deleted, whatever the count),
    /// and only there. Positions of one set correspond atom by atom.
    pub fn particle_set(&self) -> u64 {
        self.set
    }

    /// Whether the atoms move continuously from [`Self::time`] to the next frame: the frames
    /// around hold the same particles or are matched by id (false where the frame is held).
    pub fn interpolated(&self) -> bool {
        matches!(self.segment, Some((_, Some(_))))
    }

    /// Where the current atoms are at `t_end`, where the step to it ends on the next frame and
    /// that frame holds other particles (matched by id): the end of their curves, that frame's
    /// positions for those in both, the vanished on at their velocity. A step onto such a
    /// frame moves the particles by this, as far as the atoms at t move, not by their velocity
    /// at t. None otherwise: within the segment (or the next frame of the same particles)
    /// [`Self::set_time`] gives the atoms at `t_end` themselves; a held segment, or `t_end`
    /// past the next frame, is not known here.
    pub fn current_set_at(&self, t_end: f64) -> Option<Vec<DVec3>> {
        let (k, Some(c)) = self.segment.as_ref()? else {
            return None;
        };
        let x = t_end / self.frame_dt;
        let end = (*k + 1) as f64;
        let other = !self.cache.get(&(k + 1))?.same_particles(&self.cache[k]);
        (other && x + 1e-9 >= end && x <= end + 1e-6).then(|| c.p1.clone())
    }

    /// The curves of segment `k` (its frames around held); None where frame k is held: the
    /// last frame, or a next frame of other particles without ids on both sides.
    fn curves(&self, k: usize) -> Option<Curves> {
        let (f0, f1) = (&self.cache[&k], self.cache.get(&(k + 1))?);
        if f0.same_particles(f1) {
            return Some(Curves {
                p1: f1.atoms.pos.clone(),
                v0: self.tangent(k),
                v1: self.tangent(k + 1),
            });
        }
        // Other particles, but ids on both sides: those in both frames move from one to the
        // other, those only in frame k go on at their velocity and are gone at k + 1 (and
        // those only in k + 1 appear there).
        let next = f0.matched(f1, self.frame_dt)?;
        let (v0, v1) = if self.file_velocities && f0.file_velocities {
            (f0.atoms.vel.clone(), next.vel)
        } else {
            let secant: Vec<DVec3> = (f0.atoms.pos.iter().zip(&next.pos))
                .map(|(a, b)| (*b - *a) / self.frame_dt)
                .collect();
            (secant.clone(), secant)
        };
        Some(Curves { p1: next.pos, v0, v1 })
    }

    /// Moves to time `t`: the atoms (and velocities) of the sequence there. Decodes the frames
    /// it needs that are not held (waiting for them), drops those it no longer needs, and
    /// starts decoding the next ones. An error names a file that could not be decoded.
    pub fn set_time(&mut self, t: f64) -> Result<(), SceneError> {
        let last = self.paths.len() - 1;
        // A step's time is a sum of steps (0.01 · 12 is 0.11999…): within 1e-9 of a frame's
        // time it is that frame, so a frame's new particles arrive at its own step, not the next.
        let x = (t / self.frame_dt).max(0.0);
        let k = ((x + 1e-9).floor() as usize).min(last);
        let x = x.max(k as f64);
        self.collect_ahead(false)?;
        let need: Vec<usize> = (k.saturating_sub(1)..=(k + 2).min(last)).collect();
        // Frames behind the window or past the look-ahead go (a seek back decodes again).
        let keep = k.saturating_sub(1)..=k + 2 + self.lookahead;
        if !self.in_memory {
            self.cache.retain(|j, _| keep.contains(j));
        }
        self.load(need)?;
        self.time = t;
        // Onto frame k from another: other particles unless the same as that frame's (one no
        // longer held, after a seek far back or ahead, counts as other particles).
        if let Some((j, _)) = self.segment.as_ref().filter(|(j, _)| *j != k) {
            if !self.cache.get(j).is_some_and(|f| f.same_particles(&self.cache[&k])) {
                self.set += 1;
            }
        }
        let curves = match &self.segment {
            Some((j, c)) if *j == k => c.clone(),
            _ => {
                let c = self.curves(k).map(Arc::new);
                self.segment = Some((k, c.clone()));
                c
            }
        };
        let f0 = &self.cache[&k].atoms;
        match curves {
            Some(c) => {
                let s = x - k as f64;
                hermite_into(&mut self.atoms, [&f0.pos, &c.v0, &c.p1, &c.v1], s, self.frame_dt);
            }
            None if k == last => {
                self.atoms = Atoms { pos: f0.pos.clone(), vel: vec![DVec3::ZERO; f0.len()] };
            }
            None => self.atoms = f0.clone(),
        }
        self.decode_ahead(k);
        Ok(())
    }
}

/// The cubic Hermite curves from `p0` (tangents `v0`) to `p1` (`v1`) over a frame interval `d`,
/// at `s` ∈ [0, 1]: positions and their derivatives, written over `out` (its buffers reused: a
/// step of a sequence allocated two). On all cores in one pass: a frame loop's CPU work per step
/// (each atom on its own, so the result does not depend on the threads; on one below
/// [`HERMITE_PARALLEL_FROM`] atoms).
fn hermite_into(out: &mut Atoms, [p0, v0, p1, v1]: [&[DVec3]; 4], s: f64, d: f64) {
    use rayon::prelude::*;
    let (s2, s3) = (s * s, s * s * s);
    let h = [2.0 * s3 - 3.0 * s2 + 1.0, s3 - 2.0 * s2 + s, -2.0 * s3 + 3.0 * s2, s3 - s2];
    let dh =
        [6.0 * s2 - 6.0 * s, 3.0 * s2 - 4.0 * s + 1.0, -6.0 * s2 + 6.0 * s, 3.0 * s2 - 2.0 * s];
    let n = p0.len();
    out.pos.resize(n, DVec3::ZERO);
    out.vel.resize(n, DVec3::ZERO);
    let at = |i: usize, (x, v): (&mut DVec3, &mut DVec3)| {
        *x = p0[i] * h[0] + v0[i] * (d * h[1]) + p1[i] * h[2] + v1[i] * (d * h[3]);
        *v = (p0[i] * dh[0] + p1[i] * dh[2]) / d + v0[i] * dh[1] + v1[i] * dh[3];
    };
    if n < HERMITE_PARALLEL_FROM {
        out.pos.iter_mut().zip(out.vel.iter_mut()).enumerate().for_each(|(i, xv)| at(i, xv));
    } else {
        let pairs = (out.pos.par_iter_mut(), out.vel.par_iter_mut()).into_par_iter();
        pairs.enumerate().for_each(|(i, xv)| at(i, xv));
    }
}

/// [`hermite_into`] runs on one thread below this many atoms: for the r0.02 dam break's 13,824
/// the thread pool's start and join cost more than the arithmetic.
const HERMITE_PARALLEL_FROM: usize = 1 << 16;

/// The box holding the central `1 − 2q` of `points` along each axis; None without finite ones.
fn central_bounds(points: &[DVec3], q: f64) -> Option<(DVec3, DVec3)> {
    let mut axes: [Vec<f64>; 3] = Default::default();
    for p in points.iter().filter(|p| p.is_finite()) {
        for (a, v) in axes.iter_mut().zip([p.x, p.y, p.z]) {
            a.push(v);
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
    Some((DVec3::new(out[0].0, out[1].0, out[2].0), DVec3::new(out[0].1, out[1].1, out[2].1)))
}

/// Host bytes a sequence holds per atom and frame: position and velocity (f64), the Hermite
/// tangent, and the id.
pub const BYTES_PER_FRAME_ATOM: u64 = 3 * 24 + 8;

/// One file of a sequence, decoded.
struct Frame {
    /// Sorted by id where the file has ids.
    atoms: Atoms,
    /// The file's ids, sorted (each once: `read_frame` refuses a repeated one).
    ids: Option<Vec<u64>>,
    /// Whether the file has a velocity array.
    file_velocities: bool,
}

impl Frame {
    /// Whether `other` holds the same particles in the same order: the same count, and the
    /// same ids where either has ids.
    fn same_particles(&self, other: &Frame) -> bool {
        self.atoms.len() == other.atoms.len() && self.ids == other.ids
    }

    /// Frame `next` seen as this frame's particles, matched by id (both frames must have
    /// ids, each id once): a particle also in `next` takes its position and velocity there; one
    /// that `next` lacks goes on for `dt` at its velocity (the file's, or zero). None without
    /// unique ids on both sides.
    fn matched(&self, next: &Frame, dt: f64) -> Option<Atoms> {
        let (a, b) = (self.ids.as_ref()?, next.ids.as_ref()?);
        if a.len() != self.atoms.len() || b.len() != next.atoms.len() {
            return None;
        }
        let mut out = Atoms { pos: Vec::with_capacity(a.len()), vel: Vec::with_capacity(a.len()) };
        let mut j = 0;
        for (i, id) in a.iter().enumerate() {
            while j < b.len() && b[j] < *id {
                j += 1;
            }
            let (p, v) = if j < b.len() && b[j] == *id {
                (next.atoms.pos[j], next.atoms.vel[j])
            } else {
                let v = self.atoms.vel[i];
                (self.atoms.pos[i] + v * dt, v)
            };
            out.pos.push(p);
            out.vel.push(v);
        }
        Some(out)
    }

    fn bytes(&self) -> u64 {
        self.atoms.len() as u64 * BYTES_PER_FRAME_ATOM
    }
}

/// Reads one frame: refuses an empty one and non-finite velocities, maps it into the scene's
/// coordinates (`units`), runs `check`, and sorts by id so that particle k is the same particle
/// in every frame.
fn read_frame(p: &Path, units: Units, check: Option<&FrameCheck>) -> Result<Frame, SceneError> {
    let f = crate::formats::read(p)?;
    let invalid =
        |message: String| SceneError::Invalid { origin: p.display().to_string(), message };
    if f.positions.is_empty() {
        // The surface would lose every particle for good: refused, not played.
        return Err(invalid("the frame holds no particles".into()));
    }
    // The velocity array is looked up (and copied) once.
    let file_vel = f.velocities();
    if let Some(k) = file_vel.as_ref().and_then(|v| v.iter().position(|v| !v.is_finite())) {
        return Err(invalid(format!("point {k}: the velocity is not finite")));
    }
    let file_velocities = file_vel.is_some();
    let ids = f.ids();
    let n = f.positions.len();
    let mut atoms =
        Atoms { pos: f.positions, vel: file_vel.unwrap_or_else(|| vec![DVec3::ZERO; n]) };
    units.to_scene(&mut atoms.pos, &mut atoms.vel);
    // Checked in the file's order, so that an error's point k is the file's.
    if let Some(check) = check {
        check(p, &atoms)?;
    }
    let ids = match ids {
        None => None,
        Some(id) => {
            let mut order: Vec<usize> = (0..id.len()).collect();
            // Stable: of points with one id, the file's first comes first.
            order.sort_by_key(|&k| id[k]);
            // An id given twice would match particles to the wrong partners across frames:
            // refused, naming the file's point (the first repeat in the file's order).
            if let Some((first, again)) = order
                .windows(2)
                .filter(|w| id[w[0]] == id[w[1]])
                .map(|w| (w[0], w[1]))
                .min_by_key(|&(_, again)| again)
            {
                return Err(crate::formats::FormatError {
                    path: p.display().to_string(),
                    place: format!("point {again}"),
                    message: format!(
                        "id {} repeats that of point {first}: ids must be unique in a frame",
                        id[again]
                    ),
                }
                .into());
            }
            atoms.pos = order.iter().map(|&k| atoms.pos[k]).collect();
            atoms.vel = order.iter().map(|&k| atoms.vel[k]).collect();
            Some(order.iter().map(|&k| id[k]).collect())
        }
    };
    Ok(Frame { atoms, ids, file_velocities })
}

/// |v_file · Δt| / |Δx| over a sample of the atoms of two frames of the same particles (the
/// mean of the two frames' velocities against the difference).
fn motion_ratios(a: &Atoms, b: &Atoms, dt: f64) -> Vec<f64> {
    let mut ratios = Vec::new();
    for i in (0..a.len()).step_by((a.len() / 2000).max(1)) {
        let dx = b.pos[i] - a.pos[i];
        let v = (a.vel[i] + b.vel[i]) * (0.5 * dt);
        if dx.length() > 0.0 && v.is_finite() {
            ratios.push(v.length() / dx.length());
        }
    }
    ratios
}

/// Whether the files' velocities describe the motion between the frames at this playback rate:
/// the median of the sampled pairs' [`motion_ratios`] lies within [0.67, 1.5]. A sequence played
/// at a rate it was not written at (every fifth frame, a wrong --fps) fails this, and its
/// tangents then come from the positions, which always agree with the playback.
fn velocities_match_motion(ratios: &mut [f64]) -> bool {
    if ratios.is_empty() {
        return false;
    }
    let k = ratios.len() / 2;
    let (_, median, _) = ratios.select_nth_unstable_by(k, f64::total_cmp);
    (0.67..=1.5).contains(median)
}

/// A tangent no longer than three times the shorter of the two secants it was made from: the
/// Fritsch–Carlson monotonicity bound (1980), on the vector's length. Where an atom rests on
/// one side of a frame and jumps on the other (a sequence with a frame moved, a cut, a
/// teleport), the central difference would give it half the jump's speed at the frame, so the
/// Hermite curve would swing it away and back during the resting segment and arrive moving;
/// limited, it rests until the jump, which then runs from rest to rest. Where the two secants
/// are within a factor of three of the central difference (smooth motion, a parabola away from
/// its apex), the tangent is unchanged.
fn limit_jump(m: DVec3, a: DVec3, b: DVec3) -> DVec3 {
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
            seq.set_time(t).expect("held");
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
        check(&mut FrameSequence::from_frames(frames(true, true), 25.0, true), true);
    }

    /// Where a step ends on the next frame and it holds other particles (by id), the current
    /// atoms' positions there are the end of their curves: that frame's for those in it, the
    /// vanished one moved on at its velocity; within a segment, past the next frame, or onto
    /// a frame of the same particles, none are given.
    #[test]
    fn the_current_set_at_the_next_frame_is_where_the_curves_end() {
        let f = frames(true, true);
        let framed = |k: usize, keep: usize| Frame {
            atoms: Atoms { pos: f[k].pos[..keep].to_vec(), vel: f[k].vel[..keep].to_vec() },
            ids: Some((0..keep as u64).collect()),
            file_velocities: true,
        };
        // Frames 0–1 of the three particles, frame 2 without the last.
        let mut seq =
            FrameSequence::from_decoded(vec![framed(0, 3), framed(1, 3), framed(2, 2)], 25.0, true);
        seq.set_time(0.01).expect("held");
        assert!(seq.current_set_at(0.04).is_none(), "onto frame 1, the same particles");
        seq.set_time(0.05).expect("held");
        let end = seq.current_set_at(0.08).expect("the step ends on frame 2, other particles");
        assert_eq!(end.len(), 3);
        assert!(end[..2].iter().zip(&f[2].pos).all(|(a, b)| (*a - *b).length() < 1e-12));
        let gone = f[1].pos[2] + f[1].vel[2] * 0.04;
        assert!((end[2] - gone).length() < 1e-12, "{} against {gone}", end[2]);
        assert!(seq.current_set_at(0.07).is_none(), "within the segment");
        assert!(seq.current_set_at(0.09).is_none(), "past the next frame");
    }

    /// Without velocities, the difference tangents are exact for parabolas (a falling atom).
    #[test]
    fn hermite_frames_without_velocities_follow_a_parabola_exactly() {
        check(&mut FrameSequence::from_frames(frames(false, false), 25.0, false), false);
    }

    /// An atom at rest for two frames, then 5 m along x in one, then at rest: it rests until the
    /// jump, runs it from rest to rest without overshooting, and rests after. The central
    /// difference alone would give it 62.5 m/s at the frames around the jump, and swing it
    /// 0.37 m back during the resting frame.
    #[test]
    fn an_atom_that_jumps_rests_until_the_jump_and_does_not_overshoot() {
        let at = |x: f64| Atoms { pos: vec![DVec3::new(x, 1.0, 2.0)], vel: vec![DVec3::ZERO] };
        let frames = vec![at(0.0), at(0.0), at(5.0), at(5.0), at(5.0)];
        let mut seq = FrameSequence::from_frames(frames, 25.0, false);
        for k in 0..=40 {
            let t = k as f64 * 0.004;
            seq.set_time(t).expect("held");
            let (x, v) = (seq.atoms.pos[0], seq.atoms.vel[0]);
            assert!(x.is_finite() && (x.y - 1.0).abs() < 1e-12 && (x.z - 2.0).abs() < 1e-12);
            assert!((-1e-12..=5.0 + 1e-12).contains(&x.x), "t {t}: x {}", x.x);
            if !(0.04..=0.08).contains(&t) {
                let rest = if t < 0.04 { 0.0 } else { 5.0 };
                assert!((x.x - rest).abs() < 1e-12 && v.length() < 1e-9, "t {t}: {x}, {v}");
            }
        }
        // From rest to rest: half way at the middle, at 1.5 times the mean speed there.
        seq.set_time(0.06).expect("held");
        assert!(
            (seq.atoms.pos[0].x - 2.5).abs() < 1e-9 && (seq.atoms.vel[0].x - 187.5).abs() < 1e-6
        );
    }

    /// Frames of other particles with ids on both sides (particle 2 vanishes, 4 and 5 appear):
    /// particles 1 and 3 follow their Hermite curves from one frame to the next (here, with
    /// the files' velocities as tangents, straight lines at constant speed), particle 2 goes on
    /// at its velocity, and at the next frame the atoms are that frame's. Without ids the
    /// earlier frame is held.
    #[test]
    fn frames_of_other_particles_are_interpolated_by_id() {
        let v = DVec3::new(1.0, 0.0, 0.0);
        let frame = |ids: &[u64], x: f64, with_ids: bool| Frame {
            atoms: Atoms {
                pos: ids.iter().map(|&i| DVec3::new(x, i as f64, 0.0)).collect(),
                vel: vec![v; ids.len()],
            },
            ids: with_ids.then(|| ids.to_vec()),
            file_velocities: true,
        };
        for with_ids in [true, false] {
            let frames =
                vec![frame(&[1, 2, 3], 0.0, with_ids), frame(&[1, 3, 4, 5], 0.04, with_ids)];
            let mut seq = FrameSequence::from_decoded(frames, 25.0, true);
            seq.set_time(0.01).expect("held");
            let y: Vec<f64> = seq.atoms.pos.iter().map(|p| p.y).collect();
            assert_eq!(y, [1.0, 2.0, 3.0]);
            let x = if with_ids { 0.01 } else { 0.0 };
            for (p, w) in seq.atoms.pos.iter().zip(&seq.atoms.vel) {
                assert!((p.x - x).abs() < 1e-12, "ids {with_ids}: {p}");
                assert!((*w - v).length() < 1e-9, "ids {with_ids}: {w}");
            }
            seq.set_time(0.04).expect("held");
            let y: Vec<f64> = seq.atoms.pos.iter().map(|p| p.y).collect();
            assert_eq!(y, [1.0, 3.0, 4.0, 5.0]);
        }
    }
}
