//! The fate pass on the GPU (`shaders/surface/fate.wgsl`): births and deaths so that the count
//! follows the area, with no CPU round trip. CPU twin: `metasurf_core::surface::fate`.
//!
//! How it works: the particle grid is built over the current positions (`fate.grid`), then
//! `cs_flags` decides each particle's fate from what the step measured (the last
//! constrain pass's distance, the last repulsion pass's σ and force) and lists the split
//! candidates; `cs_spare` keeps the dense particles whose death would open a hole; `cs_split`
//! projects the candidates' children where their start has room (`fate::child_of`), and drops
//! those with a surviving particle other than the parent within the clearance, before or after
//! the projection; `cs_probe` lists the probing atoms whose probe
//! may seed (after the cheap tests at its start and at its first estimate, `fate::first_estimate`), `cs_project` projects those and `cs_seed` picks one per cell of `fate::seed_cell`, against the
//! survivors and the children (the lists keep the few projections off the threads that have none to do); the prefix sum of the flags ranks the
//! deaths, children and seeds, `cs_holes` and `cs_move` compact the survivors in place (the
//! survivors past n − D fill the dead slots below it), `cs_children` and `cs_seeds` append the
//! births and `cs_finish` writes the new count. No state is copied wholesale: the pass moves data
//! in proportion to the deaths and births. The count stays on the GPU:
//! [`super::GpuSurfaceParticles`] copies it into the uniforms that need it. The per-atom
//! buffers are sized for the atoms of the frame and rebuilt when a frame has more.

use super::SurfaceBuffers;
use crate::device::timing::PassTimer;
use crate::device::{
    compute_pipeline, encode_pipeline, storage, uniform, write, ComputeStage, Entry,
};
use crate::error::GpuError;
use crate::gpu_data::FateParams;
use crate::scan::Scan;
use metasurf_core::atoms::AtomStructure;
use metasurf_core::surface::fate::{probe_table_len, seed_cell, CHILD_REACH};
use metasurf_core::surface::{
    FATE_CHILD_CLEARANCE, FATE_CHILD_DISTANCE, FATE_CHILD_ROUNDS, FATE_DIE_ABOVE, FATE_OFF_SURFACE,
    FATE_PROBE_ESTIMATE, FATE_PROBE_EVERY, FATE_RATE, FATE_SEED_RADIUS, FATE_SPLIT_BELOW,
};

const ENTRIES: [&str; 16] = [
    "cs_flags",
    "cs_spare",
    "cs_split",
    "cs_room_ab",
    "cs_room_ba",
    "cs_room_done",
    "cs_probe",
    "cs_project",
    "cs_seed",
    "cs_holes",
    "cs_move",
    "cs_children",
    "cs_seeds",
    "cs_finish",
    "cs_clear",
    "cs_clear_table",
];

// The rounds alternate between the halves of `cstate`; the last must write the first.
const _: () = assert!(FATE_CHILD_ROUNDS % 2 == 0);

/// The fate pass's pipelines, scratch buffers and bind group.
#[derive(Debug)]
pub struct FatePass {
    stages: Vec<wgpu::ComputePipeline>,
    bind: wgpu::BindGroup,
    scan: Scan,
    params: wgpu::Buffer,
    // Held for the bind group (cs_clear and cs_clear_table zero them in the pass).
    _table: wgpu::Buffer,
    _lists: wgpu::Buffer,
    /// Cumulative [split, seeded, died dense, died trapped, dropped, crowded].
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
        let code = f1("metasurf.fate.code");
        let holes = f1("metasurf.fate.holes");
        let child = v4("metasurf.fate.child");
        let child_normal = v4("metasurf.fate.child_normal");
        let probe = storage(device, "metasurf.fate.probe", atom_slots as u64 * 16);
        let table_len = probe_table_len(atom_slots as usize) as u64;
        let table = storage(device, "metasurf.fate.table", table_len * 4);
        let offsets = storage(device, "metasurf.fate.offsets", (slots as u64 + 1) * 4);
        let cstate = storage(device, "metasurf.fate.cstate", 2 * cap as u64 * 4);
        let lists = storage(device, "metasurf.fate.lists", (2 + slots as u64 - cap as u64) * 4);
        let params = uniform(device, "metasurf.fate.params", &FateParams::default());
        let entries = [
            Entry::uniform("P", b.params),
            Entry::uniform("F", &params),
            Entry::read("pinfo", &b.grid.info),
            Entry::read("cell_start", &b.grid.cells),
            Entry::read("sorted_pos", &b.grid.sorted_pos),
            Entry::read("atoms_in", atoms_in),
            Entry::read_write("pos", b.pos),
            Entry::read_write("normal", b.normal),
            Entry::read_write("force_sigma", b.force_sigma),
            Entry::read_write("d_rep", b.d_rep),
            Entry::read_write("vel", b.vel),
            Entry::read_write("target_pos", b.target),
            Entry::read_write("distance", b.distance),
            Entry::read_write("timer", b.timer),
            Entry::read_write("code", &code),
            Entry::read_write("child", &child),
            Entry::read_write("child_normal", &child_normal),
            Entry::read_write("probe", &probe),
            Entry::read_write("table", &table),
            Entry::read_write("offsets", &offsets),
            Entry::read_write("holes", &holes),
            Entry::read_write("fstats", &stats),
            Entry::read_write("count", count),
            Entry::read_write("lists", &lists),
            Entry::read_write("cstate", &cstate),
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
            _table: table,
            _lists: lists,
            stats,
            atom_slots,
            atoms_in: atoms_in.clone(),
            cap,
        })
    }

    /// Writes this pass's constants: `m` atoms, the even sampling's σ, the step `dt`, the
    /// spacing, and the index of the pass (which atoms probe).
    pub fn set(
        &self,
        queue: &wgpu::Queue,
        m: u32,
        sigma_even: f64,
        dt: f64,
        spacing: f64,
        fate_index: u32,
    ) {
        let p = FateParams {
            cap: self.cap,
            m,
            table_len: probe_table_len(self.atom_slots as usize) as u32,
            slots: 2 * self.cap + self.atom_slots,
            sigma_even: sigma_even as f32,
            rate_dt: (FATE_RATE * dt) as f32,
            split_below: FATE_SPLIT_BELOW as f32,
            seed_reach: ((FATE_SEED_RADIUS + CHILD_REACH) * spacing) as f32,
            fate_index,
            die_above: FATE_DIE_ABOVE as f32,
            off_surface: FATE_OFF_SURFACE as f32,
            probe_every: FATE_PROBE_EVERY,
            clearance: (FATE_CHILD_CLEARANCE * spacing) as f32,
            seed_radius: (FATE_SEED_RADIUS * spacing) as f32,
            child_distance: (FATE_CHILD_DISTANCE * spacing) as f32,
            estimate_radius: (FATE_PROBE_ESTIMATE * (FATE_SEED_RADIUS * spacing)) as f32,
            seed_cell: seed_cell(spacing) as f32,
            _pad: [0; 3],
        };
        write(queue, &self.params, &[p]);
    }

    /// Records the whole pass, up to the new count in `count`.
    pub fn encode(
        &self,
        enc: &mut wgpu::CommandEncoder,
        timer: &mut PassTimer,
        atoms: &wgpu::BindGroup,
    ) {
        let (s, b, a) = (&self.stages, &self.bind, Some(atoms));
        let (cap, slots) = (self.cap, self.atom_slots);
        let table = probe_table_len(slots as usize) as u32;
        encode_pipeline(enc, timer, "fate.clear", &s[14], b, a, table.max(2));
        encode_pipeline(enc, timer, "fate.flags", &s[0], b, a, cap);
        encode_pipeline(enc, timer, "fate.spare", &s[1], b, a, cap);
        encode_pipeline(enc, timer, "fate.split", &s[2], b, a, cap);
        for round in 0..FATE_CHILD_ROUNDS {
            encode_pipeline(enc, timer, "fate.room", &s[3 + (round % 2) as usize], b, a, cap);
        }
        encode_pipeline(enc, timer, "fate.room", &s[5], b, a, cap);
        // The children's cell links are done with: the table serves the probes next.
        encode_pipeline(enc, timer, "fate.clear", &s[15], b, a, table);
        encode_pipeline(enc, timer, "fate.probe", &s[6], b, a, slots);
        encode_pipeline(enc, timer, "fate.project", &s[7], b, a, slots);
        encode_pipeline(enc, timer, "fate.seed", &s[8], b, a, slots.max(1));
        self.scan.encode(timer.compute_pass(enc, "fate.scan"));
        encode_pipeline(enc, timer, "fate.holes", &s[9], b, a, cap);
        encode_pipeline(enc, timer, "fate.move", &s[10], b, a, cap);
        encode_pipeline(enc, timer, "fate.children", &s[11], b, a, cap);
        encode_pipeline(enc, timer, "fate.seeds", &s[12], b, a, slots);
        encode_pipeline(enc, timer, "fate.finish", &s[13], b, a, 1);
    }
}
