//! The fate pass on the GPU (`shaders/surface/fate.wgsl`): births and deaths so that the count
//! follows the area, with no CPU round trip. CPU twin: `metasurf_core::surface::fate`.
//!
//! How it works: over the particle grid built on the current positions, `cs_flags` decides each
//! particle's fate, `cs_probe`/`cs_seed` each atom's seed, the prefix sum of the flags gives every
//! survivor, child and seed its new index, the two scatters write the new state into scratch
//! buffers, `cs_finish` writes the new count, and the scratch buffers are copied back. The count
//! stays on the GPU: [`super::GpuSurfaceParticles`] copies it into the uniforms that need it.
//! The per-atom buffers are sized for the atoms of the frame and rebuilt when a frame has more.

use super::SurfaceBuffers;
use crate::device::timing::PassTimer;
use crate::device::{
    compute_pipeline, encode_pipeline, storage, uniform, write, ComputeStage, Entry,
};
use crate::error::GpuError;
use crate::gpu_data::FateParams;
use crate::scan::Scan;
use metasurf_core::atoms::AtomStructure;
use metasurf_core::surface::fate::probe_table_len;
use metasurf_core::surface::{FATE_DIE_ABOVE, FATE_OFF_SURFACE, FATE_RATE, FATE_SPLIT_BELOW};

const ENTRIES: [&str; 6] =
    ["cs_flags", "cs_probe", "cs_seed", "cs_scatter", "cs_scatter_seeds", "cs_finish"];

/// The fate pass's pipelines, scratch buffers and bind group.
#[derive(Debug)]
pub struct FatePass {
    stages: Vec<wgpu::ComputePipeline>,
    bind: wgpu::BindGroup,
    scan: Scan,
    params: wgpu::Buffer,
    table: wgpu::Buffer,
    /// The scratch state, in the order of [`SurfaceBuffers::state`].
    pub out: Vec<wgpu::Buffer>,
    /// Cumulative [split, seeded, died dense, died trapped, dropped].
    pub stats: wgpu::Buffer,
    /// Atoms the per-atom buffers hold.
    pub atom_slots: u32,
    /// The atom positions bound (rebuilt when the atoms' buffer is replaced).
    pub atoms_in: wgpu::Buffer,
    cap: u32,
}

impl FatePass {
    /// The pass over `b`'s particles (capacity `b.n`), for up to `atom_slots` atoms whose raw
    /// positions are `atoms_in`; `count` receives the new count, `stats` the counters.
    pub fn new(
        device: &wgpu::Device,
        b: &SurfaceBuffers,
        atoms: (&wgpu::BindGroupLayout, AtomStructure),
        atoms_in: &wgpu::Buffer,
        atom_slots: u32,
        count: &wgpu::Buffer,
        stats: wgpu::Buffer,
    ) -> Result<Self, GpuError> {
        let cap = b.n;
        let slots = 2 * cap + atom_slots;
        let v4 = |l: &str| storage(device, l, cap as u64 * 16);
        let f1 = |l: &str| storage(device, l, cap as u64 * 4);
        let out = vec![
            v4("metasurf.fate.out_pos"),
            v4("metasurf.fate.out_normal"),
            v4("metasurf.fate.out_force_sigma"),
            v4("metasurf.fate.out_d_rep"),
            v4("metasurf.fate.out_vel"),
            v4("metasurf.fate.out_target"),
            f1("metasurf.fate.out_distance"),
            f1("metasurf.fate.out_timer"),
        ];
        let code = f1("metasurf.fate.code");
        let child = v4("metasurf.fate.child");
        let probe = storage(device, "metasurf.fate.probe", atom_slots as u64 * 16);
        let table_len = probe_table_len(atom_slots as usize) as u64;
        let table = storage(device, "metasurf.fate.table", table_len * 4);
        let offsets = storage(device, "metasurf.fate.offsets", (slots as u64 + 1) * 4);
        let params = uniform(device, "metasurf.fate.params", &FateParams::default());
        let entries = [
            Entry::uniform("P", b.params),
            Entry::uniform("F", &params),
            Entry::read("pinfo", &b.grid.info),
            Entry::read("cell_start", &b.grid.cells),
            Entry::read("sorted_pos", &b.grid.sorted_pos),
            Entry::read("atoms_in", atoms_in),
            Entry::read("pos", b.pos),
            Entry::read("normal", b.normal),
            Entry::read("force_sigma", b.force_sigma),
            Entry::read("d_rep", b.d_rep),
            Entry::read("vel", b.vel),
            Entry::read("target_pos", b.target),
            Entry::read("distance", b.distance),
            Entry::read("timer", b.timer),
            Entry::read_write("code", &code),
            Entry::read_write("child", &child),
            Entry::read_write("probe", &probe),
            Entry::read_write("table", &table),
            Entry::read_write("offsets", &offsets),
            Entry::read_write("out_pos", &out[0]),
            Entry::read_write("out_normal", &out[1]),
            Entry::read_write("out_force_sigma", &out[2]),
            Entry::read_write("out_d_rep", &out[3]),
            Entry::read_write("out_vel", &out[4]),
            Entry::read_write("out_target", &out[5]),
            Entry::read_write("out_distance", &out[6]),
            Entry::read_write("out_timer", &out[7]),
            Entry::read_write("fstats", &stats),
            Entry::read_write("count", count),
            Entry::read("order", &b.grid.sorted),
        ];
        let module = crate::device::shader::create_module(device, "fate", atoms.1)?;
        let first = ComputeStage::with_module(
            device,
            "fate",
            &module,
            ENTRIES[0],
            &entries,
            Some(atoms.0),
        )?;
        let mut stages = vec![first.pipeline.clone()];
        for e in &ENTRIES[1..] {
            stages.push(compute_pipeline(
                device,
                &format!("metasurf.fate.{e}"),
                &[&first.layout, atoms.0],
                &module,
                e,
            )?);
        }
        let bind = first.bind(device, &entries);
        let scan = Scan::new(device, &offsets, slots + 1)?;
        Ok(Self {
            stages,
            bind,
            scan,
            params,
            table,
            out,
            stats,
            atom_slots,
            atoms_in: atoms_in.clone(),
            cap,
        })
    }

    /// Writes this step's constants: `m` atoms, the even sampling's σ, the step `dt`, the spacing.
    pub fn set(&self, queue: &wgpu::Queue, m: u32, sigma_even: f64, dt: f64, spacing: f64) {
        let p = FateParams {
            cap: self.cap,
            m,
            table_len: probe_table_len(self.atom_slots as usize) as u32,
            slots: 2 * self.cap + self.atom_slots,
            sigma_even: sigma_even as f32,
            rate_dt: (FATE_RATE * dt) as f32,
            split_below: FATE_SPLIT_BELOW as f32,
            spacing: spacing as f32,
            _pad0: 0,
            die_above: FATE_DIE_ABOVE as f32,
            off_surface: FATE_OFF_SURFACE as f32,
            _pad: 0,
        };
        write(queue, &self.params, &[p]);
    }

    /// Records the pass up to the new count (the caller copies the scratch state back).
    pub fn encode(
        &self,
        enc: &mut wgpu::CommandEncoder,
        timer: &mut PassTimer,
        atoms: &wgpu::BindGroup,
    ) {
        enc.clear_buffer(&self.table, 0, None);
        let (s, b, a) = (&self.stages, &self.bind, Some(atoms));
        let (cap, slots) = (self.cap, self.atom_slots);
        encode_pipeline(enc, timer, "fate.flags", &s[0], b, a, cap);
        encode_pipeline(enc, timer, "fate.probe", &s[1], b, a, slots);
        encode_pipeline(enc, timer, "fate.seed", &s[2], b, a, slots.max(1));
        {
            let mut pass = timer.compute_pass(enc, "fate.scan");
            self.scan.encode(&mut pass);
        }
        encode_pipeline(enc, timer, "fate.scatter", &s[3], b, a, cap);
        encode_pipeline(enc, timer, "fate.scatter_seeds", &s[4], b, a, slots);
        encode_pipeline(enc, timer, "fate.finish", &s[5], b, a, 1);
    }
}
