//! Fluid atoms on the GPU, three ways (selectable with [`AtomStructure`]):
//! - `Grid` (default): positions and velocities are uploaded as they are and a uniform grid with
//!   cells ≥ h_a / 2 ([`ATOM_CELL`]) is built on the GPU each step by a counting sort, so nothing but the raw atoms
//!   crosses the bus;
//! - `InvertedHash`: the chapter's inverted hash, built on the CPU (metasurf_core::atoms::hash) and
//!   uploaded each frame as index table plus attribute pools; a query reads one bucket;
//! - `TraditionalHash`: the same upload with one insertion per atom; a query reads every bucket its
//!   sphere overlaps.
//!
//! All three fill the same group-1 bind group (info, index, position pool, velocity pool), so the
//! field code in `shaders/common/field.wgsl` is shared and only the lookup is spliced in.

use crate::device::timing::PassTimer;
use crate::device::{bind_entries, layout_for, storage, vec4s, write, Entry};
use crate::error::{FluidError, GpuError, SurfaceError};
use crate::gpu_data::GridInfo;
use crate::grid::GridBuild;
use metasurf_core::atoms::hash::{BuildStats, HashKind, HashParams, SpatialHash};
use metasurf_core::atoms::AtomStructure;
use metasurf_core::atoms::Atoms;

/// The atom grid's least cell, in units of h_a. A field query (radius h_a) visits the 5 × 5
/// rows of cells around x, each trimmed to the cells within h_a of x
/// (`shaders/common/atoms_grid.wgsl`): about 10.5 h_a³ of cells, against 27 h_a³ with cells
/// of h_a, so every field evaluation tests about 2.6× fewer atoms.
pub const ATOM_CELL: f64 = 0.5;

/// The atom grid's most cells per atom (its cell grows past [`ATOM_CELL`] · h_a where the
/// atoms' bounding box needs more): 8, room for a box 8× the fluid's volume at h_a = 2
/// spacings before the cells grow.
pub const ATOM_CELLS_PER_ATOM: u32 = 8;

/// The atoms of the current frame on the GPU.
#[derive(Debug)]
pub struct GpuAtoms {
    pub kind: AtomStructure,
    h_a: f64,
    m: usize,
    raw_pos: wgpu::Buffer,
    raw_vel: wgpu::Buffer,
    /// The atoms at a scene step's start, which `move_atoms` moves on into `raw_pos` for each
    /// surface substep ([`Self::upload_moving`]; Grid structure only).
    base_pos: Option<wgpu::Buffer>,
    grid: Option<GridBuild>,
    info: wgpu::Buffer,
    index: wgpu::Buffer,
    pool_pos: wgpu::Buffer,
    pool_vel: wgpu::Buffer,
    /// The group-1 bind group of the field passes.
    pub bind: wgpu::BindGroup,
    /// Cost of the last CPU hash build (hash variants only).
    pub last_build: Option<BuildStats>,
    /// Bytes uploaded by the last [`GpuAtoms::upload`].
    pub last_upload_bytes: u64,
}

fn cap_bytes(b: &wgpu::Buffer) -> u64 {
    b.size()
}

impl GpuAtoms {
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        layout: &wgpu::BindGroupLayout,
        kind: AtomStructure,
        h_a: f64,
        atoms: &Atoms,
    ) -> Result<Self, GpuError> {
        let s = |l: &str| storage(device, l, 16);
        let mut me = Self {
            kind,
            h_a,
            m: usize::MAX,
            raw_pos: s("metasurf.atoms.pos"),
            raw_vel: s("metasurf.atoms.vel"),
            base_pos: None,
            grid: None,
            info: storage(device, "metasurf.atoms.info", 48),
            index: s("metasurf.atoms.index"),
            pool_pos: s("metasurf.atoms.pool_pos"),
            pool_vel: s("metasurf.atoms.pool_vel"),
            bind: atoms_bind(device, layout, [&s("a"), &s("b"), &s("c"), &s("d")]),
            last_build: None,
            last_upload_bytes: 0,
        };
        me.upload(device, queue, layout, atoms)?;
        Ok(me)
    }

    /// Uploads one frame's atoms (and, for the hash variants, builds the hash on the CPU first).
    pub fn upload(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        layout: &wgpu::BindGroupLayout,
        atoms: &Atoms,
    ) -> Result<(), GpuError> {
        let pos = vec4s(&atoms.pos);
        let vel = vec4s(&atoms.vel);
        match self.kind {
            AtomStructure::Grid => {
                self.fit_grid(device, layout, atoms.len())?;
                write(queue, &self.raw_pos, &pos);
                write(queue, &self.raw_vel, &vel);
                self.last_upload_bytes = 32 * atoms.len() as u64;
            }
            AtomStructure::BruteForce => {
                return Err(SurfaceError::CpuOnlyStructure(self.kind.name()).into())
            }
            AtomStructure::InvertedHash | AtomStructure::TraditionalHash => {
                let hk = self.kind.hash_kind().unwrap_or(HashKind::Inverted);
                let params = HashParams::for_atoms(atoms, self.h_a, hk);
                let h = SpatialHash::build(atoms, self.h_a, hk, params);
                self.last_build = Some(h.stats);
                let index: Vec<u32> = h.index.iter().flat_map(|e| [e[0], e[1]]).collect();
                let pp = vec4s(&h.pool_pos);
                let pv = vec4s(&h.pool_vel);
                let info = GridInfo {
                    origin: [-params.offset as f32; 3],
                    cell: params.cell_size as f32,
                    dims: [params.buckets, 1, 1],
                    ncells: params.buckets,
                    hi: [0.0; 3],
                    inv_cell: (1.0 / params.cell_size) as f32,
                };
                let mut rebind = false;
                let mut ensure = |buf: &mut wgpu::Buffer, bytes: u64, label: &str| {
                    if cap_bytes(buf) < bytes.max(16) {
                        *buf = storage(device, label, bytes + bytes / 2);
                        rebind = true;
                    }
                };
                ensure(&mut self.index, index.len() as u64 * 4, "metasurf.atoms.index");
                ensure(&mut self.pool_pos, pp.len() as u64 * 16, "metasurf.atoms.pool_pos");
                ensure(&mut self.pool_vel, pv.len() as u64 * 16, "metasurf.atoms.pool_vel");
                if rebind || self.m == usize::MAX {
                    let group = [&self.info, &self.index, &self.pool_pos, &self.pool_vel];
                    self.bind = atoms_bind(device, layout, group);
                }
                self.m = atoms.len();
                // The raw positions too, in the files' order: the fate pass probes from them.
                if cap_bytes(&self.raw_pos) < pos.len() as u64 * 16 {
                    self.raw_pos = storage(device, "metasurf.atoms.pos", pos.len() as u64 * 24);
                }
                write(queue, &self.raw_pos, &pos);
                write(queue, &self.info, &[info]);
                write(queue, &self.index, &index);
                write(queue, &self.pool_pos, &pp);
                write(queue, &self.pool_vel, &pv);
                self.last_upload_bytes =
                    48 + index.len() as u64 * 4 + 32 * pp.len() as u64 + 16 * pos.len() as u64;
            }
        }
        Ok(())
    }

    /// Uploads a scene step's atoms at its start for [`Self::moving_buffers`]: their positions
    /// as the base that `move_atoms` moves on in each surface substep, their velocities as the
    /// raw ones (the field's in every substep). Grid structure only (the hashes are built on the
    /// CPU over each substep's atoms): for the others it uploads nothing and returns false.
    pub fn upload_moving(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        layout: &wgpu::BindGroupLayout,
        atoms: &Atoms,
    ) -> Result<bool, GpuError> {
        if self.kind != AtomStructure::Grid {
            return Ok(false);
        }
        self.fit_grid(device, layout, atoms.len())?;
        let m = atoms.len() as u64;
        let base = match self.base_pos.take() {
            Some(b) if b.size() >= m * 16 => b,
            _ => storage(device, "metasurf.atoms.base_pos", m * 16),
        };
        write(queue, &base, &vec4s(&atoms.pos));
        write(queue, &self.raw_vel, &vec4s(&atoms.vel));
        self.base_pos = Some(base);
        self.last_upload_bytes = 32 * m;
        Ok(true)
    }

    /// The buffers of `move_atoms` after [`Self::upload_moving`]: the base positions, the
    /// velocities, and the positions it writes (those the grid build reads).
    pub fn moving_buffers(&self) -> Option<[&wgpu::Buffer; 3]> {
        Some([self.base_pos.as_ref()?, &self.raw_vel, &self.raw_pos])
    }

    /// Reads the atoms in place from `pos` and `vel` (vec4, `m` of them: the GPU fluid's own
    /// buffers), so that nothing is uploaded per step: the grid is built over them each step.
    /// Grid structure only (the hashes are built on the CPU).
    pub fn use_buffers(
        &mut self,
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        pos: &wgpu::Buffer,
        vel: &wgpu::Buffer,
        m: u32,
    ) -> Result<(), GpuError> {
        if self.kind != AtomStructure::Grid {
            return Err(FluidError::NeedsAtomGrid(self.kind.name()).into());
        }
        self.grid_over(device, layout, pos.clone(), vel.clone(), m)?;
        self.last_upload_bytes = 0;
        Ok(())
    }

    /// Raw atom buffers of `m` atoms and a grid over them, new where the count changed.
    fn fit_grid(
        &mut self,
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        m: usize,
    ) -> Result<(), GpuError> {
        if m != self.m {
            let pos = storage(device, "metasurf.atoms.pos", m as u64 * 16);
            let vel = storage(device, "metasurf.atoms.vel", m as u64 * 16);
            self.grid_over(device, layout, pos, vel, m as u32)?;
        }
        Ok(())
    }

    /// Makes `pos` and `vel` (`m` atoms) the raw atoms, with a new grid over them and the bind
    /// group of that grid.
    fn grid_over(
        &mut self,
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        pos: wgpu::Buffer,
        vel: wgpu::Buffer,
        m: u32,
    ) -> Result<(), GpuError> {
        let cap = m.saturating_mul(ATOM_CELLS_PER_ATOM).clamp(4096, 1 << 27);
        let cell = (ATOM_CELL * self.h_a) as f32;
        let grid = GridBuild::new(device, "atoms.grid", &pos, Some(&vel), m, cap, cell)?;
        let group = [&grid.info, &grid.cells, &grid.sorted_pos, &grid.sorted_vel];
        self.bind = atoms_bind(device, layout, group);
        self.grid = Some(grid);
        self.raw_pos = pos;
        self.raw_vel = vel;
        self.m = m as usize;
        Ok(())
    }

    /// Records the per-step GPU work (the grid build; nothing for the uploaded hashes).
    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, timer: &mut PassTimer) {
        if let Some(g) = &self.grid {
            g.encode(enc, timer, "atoms.grid");
        }
    }

    /// The atoms of the frame in their own order (vec4, xyz), and how many there are.
    pub fn positions(&self) -> (&wgpu::Buffer, u32) {
        (&self.raw_pos, self.m as u32)
    }

    /// The GPU-built grid (Grid variant only), for tests.
    pub fn grid(&self) -> Option<&GridBuild> {
        self.grid.as_ref()
    }
}

/// The atom lookup's bind group entries (group 1 of the field passes, named as in
/// `shaders/common/atoms_*.wgsl`): lookup info, index table, position pool, velocity pool.
fn atoms_entries([info, index, pos, vel]: [&wgpu::Buffer; 4]) -> [Entry<'_>; 4] {
    [
        Entry::read("atom_info", info),
        Entry::read("atom_index", index),
        Entry::read("atom_pos", pos),
        Entry::read("atom_vel", vel),
    ]
}

fn atoms_bind(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    buffers: [&wgpu::Buffer; 4],
) -> wgpu::BindGroup {
    bind_entries(device, "metasurf.atoms.bind", layout, &atoms_entries(buffers))
}

/// The layout of the atom lookup's bind group.
pub fn atoms_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    let none = storage(device, "metasurf.atoms.none", 16);
    let entries = atoms_entries([&none, &none, &none, &none]);
    layout_for(device, "metasurf.atoms.layout", &entries, wgpu::ShaderStages::COMPUTE)
}
