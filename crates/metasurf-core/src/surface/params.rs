//! The parameters of the surface-particle system (read from a scene's `[surface]`) and the
//! constants derived from them.
//!
//! How it works: [`SurfaceParams`] is what a user sets (count, spacing, strengths, intervals);
//! [`StepConstants`] derives from it and the field everything a step needs in world units, once,
//! for the CPU passes and the GPU uniform alike.

use crate::field::FieldParams;
use crate::kernels::{Poly6, Spiky};
use serde::{Deserialize, Serialize};

/// Parameters of the surface-particle system.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceParams {
    /// Number of surface particles n.
    pub count: usize,
    /// Target particle spacing d (world units): `h_p` and the splat radius derive from it.
    pub spacing: f64,
    /// h_p = `h_p_factor` · d.
    #[serde(default = "defaults::h_p_factor")]
    pub h_p_factor: f64,
    /// Repulsion strength k_rep in 1/s²; s_p = k_rep · h_p⁵, so that forces scale with h_p.
    #[serde(default = "defaults::repulsion")]
    pub repulsion: f64,
    /// Damping of D_rep in 1/s (0 = Eq. 7 exactly).
    #[serde(default = "defaults::damping")]
    pub damping: f64,
    /// Feedback φ of Eq. 2 in 1/s: C decays as exp(−φ t).
    #[serde(default = "defaults::feedback")]
    pub feedback: f64,
    /// Global dispersion (§7.4) on or off.
    #[serde(default = "defaults::yes")]
    pub dispersion: bool,
    /// Each particle compares itself with a random particle every `dispersion_interval` seconds.
    #[serde(default = "defaults::dispersion_interval")]
    pub dispersion_interval: f64,
    /// Multiplies the threshold T of Eq. 12 (the chapter suggests > 1 when many move at once).
    #[serde(default = "defaults::one")]
    pub threshold_scale: f64,
    /// Splat radius = `splat_factor` · d.
    #[serde(default = "defaults::one")]
    pub splat_factor: f64,
    /// Largest displacement per step, in units of h_a.
    #[serde(default = "defaults::max_step")]
    pub max_step: f64,
    /// Distance from the surface (units of h_a) beyond which a particle is rescued.
    #[serde(default = "defaults::rescue_distance")]
    pub rescue_distance: f64,
    /// Farthest the fastest atom may move in one surface substep, in units of h_a: a scene step
    /// of `dt` runs as many surface substeps as that takes (at most [`MAX_SUBSTEPS`]), so the
    /// particles, whose steps are bounded by `max_step`, keep up with fast fluid.
    #[serde(default = "defaults::max_step")]
    pub atom_travel: f64,
    /// Where a scene step takes several surface substeps (fast atoms), only its first is a
    /// whole step (Fig. 7-2); the others are tracking substeps ([`crate::surface::
    /// SurfaceParticles::track`]): the velocity constraint and the integration alone, over the
    /// atoms moved on, D_rep decaying without a repulsion impulse, no dispersion (not in the
    /// chapter, whose steps are never substepped). The particles follow the moving surface
    /// as before; the neighbour search and dispersion, most of a step's cost at 1M particles,
    /// run once per scene step. Off by default: they leave the sampling less even (NN CV up to
    /// 0.160 against 0.140 on the r0.02 dam break at 25 fps, 0.150 against 0.128 on a coarsened
    /// `dam-break-large`; lavapipe, 2026-12-18; see the README, "Tracking substeps").
    #[serde(default)]
    pub tracking_substeps: bool,
    /// Hole filling (not in the chapter; 0 = off): every `fill_interval` seconds, points of the
    /// true isosurface with no particle within the splat radius each receive the particle of
    /// highest σ. This gives particles to surface parts that have none, such as newly split-off
    /// droplets, which dispersion cannot reach (the chapter's §7.7 names this weakness).
    #[serde(default)]
    pub fill_interval: f64,
    /// How many particles there are: `fixed` (the chapter: `count` for good, the default) or
    /// `area` (the count follows the surface's area at the spacing `spacing`, see
    /// [`crate::surface::fate`]).
    #[serde(default)]
    pub count_mode: CountMode,
    /// The most particles the `area` mode may grow to (0: 4 × `count`).
    #[serde(default)]
    pub budget: usize,
    /// Seconds of surface steps (fate passes included) over the atoms of t = 0, held still,
    /// before the first step (0: none; not in the chapter). The particles start on spheres
    /// around the atoms and need a few tenths of a second to spread; this lets them do it
    /// before the fluid moves, so the first frames are already an even sampling. Particle files
    /// use 0.2 s.
    #[serde(default)]
    pub settle: f64,
    /// Surface steps over the atoms of a step's end, held still, where the step changed the
    /// set of atoms (a frame sequence whose particles come and go), each after a fate pass in
    /// the area mode (not in the chapter). New atoms bring surface that no particle is near,
    /// and a frame is shown right after the step that brings them. On an emitter jet
    /// (SPlisHSPlasH, 8,250 → 9,654 particles with ids, 25 fps, GPU path on lavapipe,
    /// 2026-12-18), holes at the splat radius every 0.1 s from 0.1 s to 1.2 s: worst 1.49 %,
    /// mean 0.55 % with none; 0.83 %, 0.27 % with 1; 0.43 %, 0.18 % with 2; 0.33 %, 0.09 %
    /// with 4, for 50 % more wall time on that sequence, whose every frame brings atoms.
    /// Sequences of constant count never take them.
    #[serde(default = "defaults::catch_up")]
    pub catch_up: u32,
    /// The area mode's fate pass runs at the end of a scene step once at least
    /// `fate_interval` seconds have passed since the last one (0, the default: after every
    /// scene step; not in the chapter). Its rates are per second, so a pass after a longer
    /// wait splits and retires as much as the passes it stands for. The settling and
    /// catch-up steps keep a pass each. At 1M particles one pass costs about twice a surface
    /// step; a frame loop that can wait a few steps for new surface to be covered trades that
    /// here (see the README, "The fate pass's cadence").
    #[serde(default)]
    pub fate_interval: f64,
}

/// The time since the area mode's last fate pass ([`SurfaceParams::fate_interval`]), kept by
/// the frame loops (`Simulation`, the GPU's `LiveScene`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FateClock {
    /// Seconds since the last pass.
    pub elapsed: f64,
}

impl FateClock {
    /// A scene step of `dt` has passed: Some(the seconds since the last pass, this step's
    /// included) where the pass is due after it (the clock starts again), None where not yet.
    pub fn tick(&mut self, dt: f64, interval: f64) -> Option<f64> {
        self.elapsed += dt;
        (self.elapsed >= interval * (1.0 - 1e-9)).then(|| std::mem::take(&mut self.elapsed))
    }
}

/// How the number of surface particles is set (see [`SurfaceParams::count_mode`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum CountMode {
    /// `count` particles for the whole run, as in the chapter.
    #[default]
    Fixed,
    /// Particles split where the sampling is thin, die where it is dense or where they are
    /// trapped off the surface, and are seeded on surface that has none near: the count follows
    /// the area, within the budget.
    Area,
}

mod defaults {
    pub fn catch_up() -> u32 {
        4
    }
    pub fn h_p_factor() -> f64 {
        2.0
    }
    pub fn repulsion() -> f64 {
        40.0
    }
    pub fn damping() -> f64 {
        20.0
    }
    pub fn feedback() -> f64 {
        40.0
    }
    pub fn yes() -> bool {
        true
    }
    pub fn dispersion_interval() -> f64 {
        0.1
    }
    pub fn one() -> f64 {
        1.0
    }
    pub fn max_step() -> f64 {
        0.25
    }
    pub fn rescue_distance() -> f64 {
        0.5
    }
}

/// Convergence tolerance of the projections of rescue and dispersion, in units of h_a (loose
/// enough for f32 on the GPU, where positions carry about 1e-7 relative error).
pub const PROJECT_TOL: f64 = 1e-4;

/// Longest Newton step of those projections, in units of h_a.
pub const PROJECT_MAX_STEP: f64 = 0.25;

/// Newton iterations of those projections.
pub const PROJECT_ITERATIONS: u32 = 12;

/// Most surface substeps one scene step runs (see [`SurfaceParams::atom_travel`]).
pub const MAX_SUBSTEPS: u32 = 64;

/// At most this fraction of the particles moves in one hole-filling pass.
pub const FILL_MAX_FRACTION: f64 = 0.02;

/// The fate pass's thresholds on r = σ / σ_even: a particle may split below the first and die
/// above the second, so the noise of a settled sampling causes little churn. Split starts at 1
/// (not below): a settled but disordered sampling has σ ≈ 1.1 σ_even at one particle per
/// spacing², since σ is convex in the neighbour distances (measured on the dam break: at
/// σ / σ_even 0.93 the count was 0.85 of the area over spacing²).
pub const FATE_SPLIT_BELOW: f64 = 1.0;
pub const FATE_DIE_ABOVE: f64 = 1.25;

/// A child needs this much room (units of the spacing): none lands where a surviving particle
/// other than its parent is nearer, nor another child placed (see [`super::fate`]). On the dam
/// break r = 0.02 (CPU, 32,768 particles to start, metrics every 0.04 s over its first second),
/// 0.5 took the worst NN CV from 0.189 to 0.154, the holes max 0.41 → 0.43 % (mean 0.049 →
/// 0.067 %); tested against the particles' positions at the step's start instead of their
/// current ones, only to 0.169; 0.7 raised the mean holes by half. With seeds at one spacing
/// ([`FATE_SEED_RADIUS`], which fill the gaps that crowded children leave), 0.6 since
/// 2026-12-18: the same dam break at 7,800, 8,192 and 8,600 particles worst NN CV 0.154, 0.150,
/// 0.152 → 0.142, 0.142, 0.140 and mean holes 0.038, 0.023, 0.033 → 0.023, 0.015, 0.018 %; the
/// r = 0.01 dam break's first 0.2 s CV 0.114 → 0.101, mean holes 0.113 → 0.102 %; the emitter
/// jet mean holes 0.033 → 0.044 % (worst 0.155 → 0.245 %), CV 0.103 → 0.102; the counts 2–4 %
/// lower. 0.7: CV 0.145 and mean holes 0.022 % on the dam break at 8,192, the counts 7–10 %
/// lower.
pub const FATE_CHILD_CLEARANCE: f64 = 0.6;

/// A child lands this many spacings from its parent (before its projection onto F = iso), along
/// the tangential part of the parent's repulsion force. In a stretched sampling the biggest gap's
/// centre is about 0.6 of the neighbour distance from the particles around it, so a child one
/// spacing away landed near the gap's far side, and four children in five were refused as
/// crowded on the growing r = 0.01 dam break. 0.8 since 2026-12-18 (CPU, frames every 0.04 s
/// after 0.1 s, 1 → 0.8): that dam break's first 0.32 s mean holes 0.176 → 0.152 % (worst 0.425
/// → 0.40 %), NN CV 0.128 → 0.123; the r = 0.02 dam break (8,192) worst NN CV 0.142 → 0.134;
/// the emitter jet's mean holes 0.044 → 0.039 %. 0.7: 0.144 % on the r = 0.01 frames but NN CV
/// 0.147 on the r = 0.02 dam break.
pub const FATE_CHILD_DISTANCE: f64 = 0.8;

/// Rounds of the fate pass's choice among children that are too near each other
/// ([`super::fate::apart`]); chains of more conflicts than this drop their tail.
pub const FATE_CHILD_ROUNDS: u32 = 4;

/// In the area count mode a particle where |∇F| < this · iso / h_a counts as off the surface
/// (the constrain pass gives it an infinite distance, rescue leaves it, and the fate pass
/// removes it): F is a plateau at the iso level there (a piece about to
/// vanish, too few atoms to hold a surface), where no surface point is near and the first-order
/// distance |C| / |∇F| is ill-conditioned. On a settled surface |∇F| h_a / iso is 1.5–2.5.
/// Nor may probes seed there. 0.3 since 2026-12-24 (was 0.5): the sheets that splashing fluid
/// throws up are real surface with |∇F| h_a / iso of 0.2–0.5 over many atoms (14–19 within h_a),
/// and 0.5 left them bare: `double-dam-break` at 46,620 atoms (GPU path, lavapipe, every 0.1 s
/// to 0.8 s) had holes up to 1.8 % (mean 0.60 %), all "thin" (`examples/hole_map.rs` found the
/// bare points' median |∇F| h_a / iso at 0.36 against 2.2 over the whole surface); 0.3 leaves
/// 0.33 % (mean 0.15 %), 0.2 0.24 % (mean 0.10 %). The particles on the shallow parts follow
/// the surface less closely: on the sequences (every 0.04 s after 0.1 s) 0.5 → 0.3 → 0.2 took
/// the emitter jet's worst holes 0.130 → 0.075 → 0.045 % and its worst adherence RMS 0.0040 →
/// 0.0049 → 0.0056 h_a, the double dam break of `scripts/sequences` 0.040 → 0.045 → 0.020 % and
/// 0.0060 → 0.0070 → 0.0077 h_a (NN CV 0.138 → 0.144 → 0.146), and 0.2 put the adherence of the
/// sequence whose particles appear by id (`tests/sequences.rs`) at 0.28 s within 0.2 % of
/// issue 10's bar (0.009987 h_a; 0.0098 at 0.3, 0.0097 at 0.5).
pub const FATE_MIN_GRADIENT: f64 = 0.3;

/// The fate pass removes a particle farther than this from the surface (units of h_a, by
/// |C| / |∇F| over the atoms at the step's end, and then by the particle's projection onto the
/// surface, [`super::fate::fate_distance`]): it has lost its surface (a piece that vanished or merged),
/// and children and seeds replace it where there is surface. Nearer ones are rescued by the next
/// step's projection. 0.15 rather than 0.25 (CPU, 8,192 particles to start, every 0.04 s): on
/// the drop, where a droplet merging at 1.08 s left particles 0.4–0.5 h_a off the surface, the
/// worst adherence RMS 0.0117 → 0.0078 h_a; on the 2 s dam break r = 0.02, 0.0079 → 0.0059 h_a
/// and the worst holes 0.24 → 0.18 %, the NN CV unchanged.
pub const FATE_OFF_SURFACE: f64 = 0.15;

/// The fate pass's rate in 1/s: a particle past a threshold splits or dies with probability
/// `FATE_RATE · dt · (how far past)` per step (at most 1), so at 800/s and dt = 0.01 a particle
/// 12.5 % below σ_even splits in the step it is found there (the dam break's surface grows by
/// 25 % in 0.1 s; 10/s and 50/s lagged it). 100/s (until 2026-12-17) left the growing dam
/// break with a nearest-neighbour CV of 0.158 (bar 0.15); 200/s 0.154, 400/s 0.154, 800/s
/// 0.149, with its worst holes 0.28 → 0.15 % (SPlisHSPlasH r0.02, 25 fps, 1 s, 8,192
/// particles, CPU); on the drop its worst holes rose 0.025 → 0.105 % (mean 0.017 %).
pub const FATE_RATE: f64 = 800.0;

/// A probe seeds a particle where no particle is within this many spacings of its surface
/// point (nor the child placed in the same pass of one of them, [`super::fate::seed_covered`]):
/// where the default splat (radius one spacing) leaves the surface uncovered, the hole metric's
/// own test. Until 2026-12-18 it was h_p (2 spacings), so gaps between one and two spacings wide
/// were left to fission, which places a child only where its parent's repulsion force points
/// (and found more than half of its children crowded). Measured frames every 0.04 s after 0.1 s,
/// mean holes over the frames (h_p → 1 spacing), CPU reference: the emitter jet 0.072 → 0.033 %
/// (worst frame 0.54 → 0.18 %); the r = 0.01 dam break's first 0.2 s (131,072 particles, three
/// frames) 0.118 → 0.090 %; the r = 0.02 dam break at 7,800, 8,192 and 8,600 particles 0.032 →
/// 0.027 % on average (its worst frame, 0.13–0.34 %, moves as much with the particle count
/// alone), its worst NN CV 0.149–0.155 either way. 1.5 spacings gave the jet 0.058 %. With the
/// children test added: the jet 0.033 % (worst 0.155 %), the r = 0.01 frames 0.113 %, the r =
/// 0.02 dam break at 8,192 0.023 %; GPU path (lavapipe) the jet 0.028 % (worst 0.165 %). The
/// cost: fewer probes are skipped as surely covered, so more are projected.
pub const FATE_SEED_RADIUS: f64 = 1.0;

/// A probe whose first estimate of its surface point (the projection's first Newton step from
/// its start, `x0 − C ∇F / |∇F|²` clamped as the projection clamps it,
/// [`super::fate::first_estimate`]) has a surviving particle within this fraction of the seed
/// radius is taken as covered and not projected: where the estimate is off by less than the
/// rest of the radius, the projected point is covered too, and where it is off by more, the
/// probes of the next passes (fresh directions) try again. Each projection costs up to
/// [`super::StepConstants::project_iterations`] field evaluations. Counted over every fate pass
/// of two sequences (CPU reference, 2026-12-24; the r0.02 dam break at 32,768 particles, the
/// drop at 16,384, frames every 0.04 s, 400,000 probes that passed the start's tests each):
/// 0.5 skips 52 % and 57 % of the projections, 0.75 83 % and 90 %, 1.0 93 % and 99 %; of the
/// skipped, none would have seeded at 0.5 and 0.75, 2 and 1 (of 1,144 and 119 seeds) at 1.0.
/// With 0.5, `simulate --gpu` of the r0.02 dam break gave every metric of every frame as before
/// to the digit.
pub const FATE_PROBE_ESTIMATE: f64 = 0.75;

/// Each fate pass probes from one atom in this many, in turn (atom a when
/// `(a + fate pass index) % FATE_PROBE_EVERY == 0`). 1: every atom, every step. Fewer probes
/// slow the seeding of new surface: a ball that appears bare was still 0.52 % uncovered after
/// 0.1 s at 2 and 1.2 % at 4 (tests/files.rs, CPU; bar 0.5 %), against 0.0 % at 1.
pub const FATE_PROBE_EVERY: u32 = 1;

/// The side of the probe table's cells, in spacings: a fate pass seeds at most one particle a
/// cell ([`super::fate::seed_cell`]), so this bounds how fast bare surface is covered (a plane
/// cuts 1/c² to √3/c² cells a spacing²: at 2, a bare patch gets about a quarter of the even
/// sampling in one pass). 2 = h_p at the default `h_p_factor`, which it was tied to until
/// 2026-12-24. Smaller cells seeded faster but not much: full-size `dam-break-large` at 0.3 s,
/// whose holes were then mostly on cavities inside the fluid (lavapipe; README, "Scenes at
/// scale"), had holes of 8.65 % at 2, 8.07 % at 1.5 and 7.70 % at 1.
pub const FATE_SEED_CELL: f64 = 2.0;

impl SurfaceParams {
    /// `count` particles of spacing `spacing`, every other setting at its default.
    pub fn new(count: usize, spacing: f64) -> Self {
        Self {
            count,
            spacing,
            h_p_factor: defaults::h_p_factor(),
            repulsion: defaults::repulsion(),
            damping: defaults::damping(),
            feedback: defaults::feedback(),
            dispersion: defaults::yes(),
            dispersion_interval: defaults::dispersion_interval(),
            threshold_scale: defaults::one(),
            splat_factor: defaults::one(),
            max_step: defaults::max_step(),
            rescue_distance: defaults::rescue_distance(),
            atom_travel: defaults::max_step(),
            tracking_substeps: false,
            fill_interval: 0.0,
            count_mode: CountMode::Fixed,
            budget: 0,
            settle: 0.0,
            catch_up: defaults::catch_up(),
            fate_interval: 0.0,
        }
    }

    /// The most particles there may be: `count` in the fixed mode, the budget (0: 4 × `count`)
    /// in the area mode, and never fewer than `count`.
    pub fn capacity(&self) -> usize {
        match self.count_mode {
            CountMode::Fixed => self.count,
            CountMode::Area if self.budget == 0 => self.count.saturating_mul(4),
            CountMode::Area => self.budget.max(self.count),
        }
    }

    pub fn h_p(&self) -> f64 {
        self.h_p_factor * self.spacing
    }

    /// s_p of Eq. 5.
    pub fn s_p(&self) -> f64 {
        self.repulsion * self.h_p().powi(5)
    }

    pub fn splat_radius(&self) -> f64 {
        self.splat_factor * self.spacing
    }

    /// σ (Eq. 5) of a particle in an even sampling: a flat hexagonal lattice with one particle
    /// per spacing² of area (nearest neighbours at spacing·(2/√3)^½), self included. The
    /// renderer's adaptive splat size compares each particle's σ with this.
    pub fn even_sigma(&self) -> f64 {
        let a = self.spacing * (2.0 / 3f64.sqrt()).sqrt();
        let h = self.h_p();
        let kernel = Spiky::new(h);
        let k = (h / a).ceil() as i64 + 2;
        let mut sigma = 0.0;
        for i in -k..=k {
            for j in -k..=k {
                let x = a * (i as f64 + 0.5 * j as f64);
                let y = a * (0.5 * 3f64.sqrt() * j as f64);
                sigma += kernel.value_r((x * x + y * y).sqrt());
            }
        }
        self.s_p() * sigma
    }

    /// T of Eq. 12: ½ s_p W_p(0, h_p), times `threshold_scale`.
    pub fn dispersion_threshold(&self) -> f64 {
        0.5 * self.s_p() * Spiky::new(self.h_p()).value_r(0.0) * self.threshold_scale
    }

    /// Surface substeps for a scene step of `dt` over atoms whose fastest moves at `v_max`
    /// (world units per second): enough that it moves at most `atom_travel · h_a` per substep,
    /// 1 for slow atoms, at most [`MAX_SUBSTEPS`] (and 1 for a speed that is not finite).
    ///
    /// With [`Self::tracking_substeps`] all but the first of them are tracking substeps.
    pub fn substeps(&self, v_max: f64, dt: f64, h_a: f64) -> u32 {
        let k = (v_max * dt / (self.atom_travel * h_a)).ceil();
        if k.is_finite() && k > 1.0 {
            (k as u32).min(MAX_SUBSTEPS)
        } else {
            1
        }
    }

    /// The same system with another particle count: the spacing scales by √(n_old / n_new) so the
    /// particles still cover the same area.
    pub fn with_count(&self, count: usize) -> Self {
        let mut p = self.clone();
        p.spacing = self.spacing * (self.count as f64 / count.max(1) as f64).sqrt();
        p.count = count;
        p
    }
}

/// The constants of a surface step derived from the scene's [`SurfaceParams`] and
/// [`FieldParams`], in world units. They are computed here and only here: the CPU passes read
/// them, and the GPU's uniform (`metasurf_gpu::gpu_data::SimParams`) is filled from them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepConstants {
    pub h_a: f64,
    pub iso: f64,
    /// s_a · the poly6 normalisation 315 / (64 π h_a⁹): F(x) = this · Σ (h_a² − r²)³.
    pub field_scale: f64,
    /// ε of Eq. 2's regularised denominator `max(|∇F|², ε²)`: 1e-3 · iso / h_a.
    pub eps: f64,
    pub h_p: f64,
    pub s_p: f64,
    /// s_p · the spiky normalisation 15 / (π h_p⁶): σ = this · Σ (h_p − r)³.
    pub repulsion_scale: f64,
    pub splat_radius: f64,
    /// Longest displacement of one integration step.
    pub max_step: f64,
    /// Distance from the surface beyond which a particle is rescued.
    pub rescue_distance: f64,
    /// T of Eq. 12.
    pub threshold: f64,
    /// The projections of rescue and dispersion: tolerance, longest step, iterations.
    pub project_tol: f64,
    pub project_max_step: f64,
    pub project_iterations: u32,
    /// The area count mode: |∇F| below this is a plateau at the iso level, where a particle
    /// counts as off the surface ([`FATE_MIN_GRADIENT`] iso / h_a; 0 in the fixed mode).
    pub min_gradient: f64,
}

impl StepConstants {
    /// The longest displacement of one integration step over atoms whose fastest moves
    /// `atom_travel` (world units) in it: `max_step`, or that travel where it is longer. With
    /// the substeps of [`SurfaceParams::substeps`] the travel is within `atom_travel · h_a`
    /// (= `max_step` by default), so this changes nothing, except where the atoms outrun
    /// [`MAX_SUBSTEPS`] substeps (a frame that jumps): there the particles, which Eq. 2 moves
    /// with the surface, may move as far as the atoms do rather than fall behind and die.
    /// Not in the chapter, whose step has no bound.
    pub fn step_bound(&self, atom_travel: f64) -> f64 {
        if atom_travel.is_finite() {
            self.max_step.max(atom_travel)
        } else {
            self.max_step
        }
    }

    pub fn new(p: &SurfaceParams, f: &FieldParams) -> Self {
        let h_p = p.h_p();
        Self {
            h_a: f.h_a,
            iso: f.iso,
            field_scale: f.s_a * Poly6::new(f.h_a).norm(),
            eps: 1e-3 * f.iso / f.h_a,
            h_p,
            s_p: p.s_p(),
            repulsion_scale: p.s_p() * Spiky::new(h_p).norm(),
            splat_radius: p.splat_radius(),
            max_step: p.max_step * f.h_a,
            rescue_distance: p.rescue_distance * f.h_a,
            threshold: p.dispersion_threshold(),
            project_tol: PROJECT_TOL * f.h_a,
            project_max_step: PROJECT_MAX_STEP * f.h_a,
            project_iterations: PROJECT_ITERATIONS,
            min_gradient: match p.count_mode {
                CountMode::Fixed => 0.0,
                CountMode::Area => FATE_MIN_GRADIENT * f.iso / f.h_a,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One substep while the fastest atom moves at most `atom_travel · h_a` per step; else
    /// enough that it does in each; capped, and one for a speed that is not a number.
    #[test]
    fn substeps_follow_the_fastest_atom() {
        let p = SurfaceParams::new(100, 0.01); // atom_travel 0.25
        let (dt, h_a) = (0.01, 0.05);
        assert_eq!(p.substeps(0.0, dt, h_a), 1);
        assert_eq!(p.substeps(1.25, dt, h_a), 1); // 0.0125 = exactly 0.25 h_a per step
        assert_eq!(p.substeps(1.26, dt, h_a), 2);
        assert_eq!(p.substeps(3.0, dt, h_a), 3); // 0.6 h_a per step: 3 substeps of 0.2 h_a
        assert_eq!(p.substeps(1e9, dt, h_a), MAX_SUBSTEPS);
        assert_eq!(p.substeps(f64::INFINITY, dt, h_a), 1);
        assert_eq!(p.substeps(f64::NAN, dt, h_a), 1);
        let k = p.substeps(3.0, dt, h_a) as f64;
        assert!(3.0 * dt / k <= p.atom_travel * h_a + 1e-15);
    }
}
