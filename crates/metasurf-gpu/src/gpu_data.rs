//! The structs shared with WGSL (`shaders/common/params.wgsl`, `shaders/common/render.wgsl` and the passes' own uniforms).
//!
//! How it works: every struct is `#[repr(C)]` + `bytemuck::Pod` and holds only 4-byte scalars or
//! arrays of them laid out as WGSL lays them out; a compile-time assertion pins each size, and a
//! test (`tests/shaders.rs`) checks the sizes against naga's layout of the composed shaders.

use bytemuck::{Pod, Zeroable};

/// `SimParams` of params.wgsl: the constants of one step.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct SimParams {
    pub n: u32,
    pub m: u32,
    pub seed: u32,
    pub step: u32,
    pub h_a: f32,
    /// s_a · 315 / (64 π h_a⁹).
    pub fa: f32,
    pub iso: f32,
    pub eps: f32,
    pub h_p: f32,
    /// s_p · 15 / (π h_p⁶).
    pub fp: f32,
    pub dt: f32,
    pub damping: f32,
    pub feedback: f32,
    pub splat_radius: f32,
    pub max_step: f32,
    pub rescue_dist: f32,
    pub dispersion: u32,
    pub disp_interval: f32,
    pub threshold: f32,
    pub proj_tol: f32,
    pub proj_max_step: f32,
    pub raster_size: u32,
    pub proj_iterations: u32,
    pub count_mode: u32,
    /// Area count mode: FATE_MIN_GRADIENT · iso / h_a (0 in the fixed mode).
    pub min_gradient: f32,
    /// 1 in a tracking substep (`GpuSurfaceParticles::track`): D_rep takes no repulsion
    /// impulse, it only decays.
    pub tracking: u32,
    /// `move_atoms`: the seconds that the substep's atoms moved on from the scene step's start
    /// ([`crate::surface::GpuSurfaceParticles::moving_steps`]).
    pub atom_time: f32,
    pub _pad: u32,
}
const _: () = assert!(size_of::<SimParams>() == 112);

/// `GridInfo` of params.wgsl: a dense grid (origin, cell, dims) or a hash (origin = −c,
/// dims\[0\] = buckets).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct GridInfo {
    pub origin: [f32; 3],
    pub cell: f32,
    pub dims: [u32; 3],
    pub ncells: u32,
    pub hi: [f32; 3],
    pub inv_cell: f32,
}
const _: () = assert!(size_of::<GridInfo>() == 48);

/// `BuildParams` of grid/build.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct BuildParams {
    pub n: u32,
    pub cap: u32,
    pub radius: f32,
    /// 1 where the build gathers velocities too (`cs_rank` writes `sorted_vel`).
    pub with_vel: u32,
    /// The scan's levels (entries of the build's `scan_args`).
    pub levels: u32,
    pub _pad: [u32; 3],
}
const _: () = assert!(size_of::<BuildParams>() == 32);

/// `FateParams` of surface/fate.wgsl: the fate pass's own constants.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct FateParams {
    pub cap: u32,
    pub m: u32,
    pub table_len: u32,
    pub slots: u32,
    pub sigma_even: f32,
    pub rate_dt: f32,
    pub split_below: f32,
    /// How far from a seed the seeds' test looks for parents of placed children (world units,
    /// (`FATE_SEED_RADIUS` + `fate::CHILD_REACH`) · spacing).
    pub seed_reach: f32,
    /// The fate pass's index (atom a probes where (a + this) % `probe_every` = 0).
    pub fate_index: u32,
    pub die_above: f32,
    pub off_surface: f32,
    pub probe_every: u32,
    /// A child's room: no surviving particle but its parent may be nearer (world units).
    pub clearance: f32,
    /// A probe seeds where no particle is within this (world units, `FATE_SEED_RADIUS` · spacing).
    pub seed_radius: f32,
    /// A child's distance from its parent (world units, `FATE_CHILD_DISTANCE` · spacing).
    pub child_distance: f32,
    /// A probe whose first estimate has a surviving particle within this is not projected
    /// (world units, `FATE_PROBE_ESTIMATE` · `FATE_SEED_RADIUS` · spacing).
    pub estimate_radius: f32,
    /// The side of the probe table's cells: at most one seed a cell a pass (world units,
    /// `fate::seed_cell`).
    pub seed_cell: f32,
    pub _pad: [u32; 3],
}
const _: () = assert!(size_of::<FateParams>() == 80);

/// `LenParams` of common/params.wgsl (the scan's and the copy kernel's uniform): one length.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct LenParams {
    pub n: u32,
    pub _pad: [u32; 3],
}
const _: () = assert!(size_of::<LenParams>() == 16);

/// `ScanParams` of grid/scan.wgsl: a level's length at most and its entry in the lengths.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct ScanParams {
    pub n: u32,
    pub entry: u32,
    pub _pad: [u32; 2],
}
const _: () = assert!(size_of::<ScanParams>() == 16);

impl ScanParams {
    pub fn new(n: u32, entry: u32) -> Self {
        Self { n, entry, _pad: [0; 2] }
    }
}

/// `RenderParams` of shaders/common/render.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct RenderParams {
    pub view_proj: [[f32; 4]; 4],
    pub inv_view_proj: [[f32; 4]; 4],
    pub eye: [f32; 4],
    /// Unit vector towards the sun.
    pub light: [f32; 4],
    pub width: u32,
    pub height: u32,
    pub n: u32,
    /// `crate::render::RenderFlags` bits.
    pub flags: u32,
    pub splat_radius: f32,
    pub vis_offset: f32,
    pub step: f32,
    pub focal_px: f32,
    /// The glass container (an open cylinder): centre x, bottom y, centre z, radius.
    pub glass: [f32; 4],
    /// Top y of the glass, wall thickness, 1 when there is a glass, unused.
    pub glass_top: [f32; 4],
    /// Adaptive splat size: largest scale (≤ 1: fixed size), σ of an even sampling.
    pub adaptive: [f32; 2],
    /// `crate::render::TestSwitches` bits: tests only, 0 in every production render.
    pub test_switches: u32,
    pub _pad: u32,
    /// View ray (unnormalised) through the centre of pixel (0, 0), and its change per pixel in x
    /// and in y.
    pub ray00: [f32; 4],
    pub ray_dx: [f32; 4],
    pub ray_dy: [f32; 4],
}
const _: () = assert!(size_of::<RenderParams>() == 288);

/// `McParams` of render/mc.wgsl: marching cubes at `res` cells along the longest axis.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct McParams {
    pub res: u32,
    pub cap_cells: u32,
    pub cap_tris: u32,
    pub _pad: u32,
}
const _: () = assert!(size_of::<McParams>() == 16);

/// `FluidParams` of `shaders/fluid/pbf.wgsl`: the constants of one fluid substep.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct FluidParams {
    pub n: u32,
    /// 0 open, 1 box, 2 cylinder.
    pub container: u32,
    pub tensile_n: i32,
    pub wells: u32,
    pub dt: f32,
    pub h: f32,
    pub mass: f32,
    pub rest_density: f32,
    pub volume: f32,
    pub epsilon: f32,
    pub tensile: f32,
    pub inv_w_dq: f32,
    pub xsph: f32,
    pub poly6: f32,
    pub spiky: f32,
    /// Neighbour slots kept per atom ([`crate::fluid::neighbour_slots`]).
    pub max_neighbours: u32,
    pub gx: f32,
    pub gy: f32,
    pub gz: f32,
    /// Cylinder top (3e38 when open).
    pub top: f32,
    /// Box min; cylinder (centre x, bottom, centre z).
    pub lox: f32,
    pub loy: f32,
    pub loz: f32,
    pub radius: f32,
    /// Box max.
    pub hix: f32,
    pub hiy: f32,
    pub hiz: f32,
    /// `cs_advance`: the fraction of dt by which `start` moves on along `motion`.
    pub advance: f32,
    /// `cs_update`: the density from which an atom counts for the dense top speed
    /// ([`crate::fluid::DENSE_FRACTION`] of the rest density).
    pub dense_density: f32,
    pub _pad: [u32; 3],
    /// Per well: (centre, strength), (axis · amplitude, period).
    pub well: [[f32; 4]; 8],
}
const _: () = assert!(size_of::<FluidParams>() == 256);
