//! The tile-binned compute splat back end (the default; `shaders/render/splat_tiled.wgsl`).

use super::splats::SplatInputs;
use crate::device::pipeline::{check_binding, compute_pipeline};
use crate::device::readback::PendingRead;
use crate::device::resources::storage;
use crate::device::shader::create_module;
use crate::device::stage::encode_pipeline;
use crate::device::timing::PassTimer;
use crate::device::{bind_entries, checked_layout, Entry};
use crate::error::GpuError;
use crate::scan::Scan;
use metasurf_core::atoms::AtomStructure;

/// The tile-binned compute back end (`splat_tiled.wgsl`): count per tile, scan, scatter splat
/// indices into per-tile lists, then one workgroup per 16×16 tile blends its splats into the
/// tile's depth and alpha buffers in workgroup memory (no global atomics per pixel).
#[derive(Debug)]
pub struct TiledSplats {
    count: wgpu::ComputePipeline,
    scatter: wgpu::ComputePipeline,
    render: wgpu::ComputePipeline,
    bind: wgpu::BindGroup,
    scan: Scan,
    tile_start: wgpu::Buffer,
    tile_fill: wgpu::Buffer,
    tiles: u32,
    /// Capacity of the tile lists (splat–tile pairs).
    pub cap: u32,
    n: u32,
}

/// Tile-list entries to allocate before the first frame says how many there are.
pub fn initial_list_capacity(n: u32) -> u32 {
    n.saturating_mul(4).max(1 << 16)
}

impl TiledSplats {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        device: &wgpu::Device,
        input: SplatInputs,
        (width, height): (u32, u32),
        cap: u32,
    ) -> Result<Self, GpuError> {
        let SplatInputs { params, pos, normal, force_sigma, image, depth, n } = input;
        check_binding(device, || format!("{cap} splat tile entries"), cap as u64 * 4)?;
        let tiles = width.div_ceil(16) * height.div_ceil(16);
        let tile_start = storage(device, "metasurf.splats.tile_start", (tiles as u64 + 1) * 4);
        let tile_fill = storage(device, "metasurf.splats.tile_fill", tiles as u64 * 4);
        let list = storage(device, "metasurf.splats.list", cap as u64 * 4);
        let entries = [
            Entry::uniform("R", params),
            Entry::read("pos", pos),
            Entry::read("normal", normal),
            Entry::read_write("tile_start", &tile_start),
            Entry::read_write("tile_fill", &tile_fill),
            Entry::read_write("list", &list),
            Entry::read_write("image", image),
            Entry::read("force_sigma", force_sigma),
            Entry::read_write("depth", depth),
        ];
        let l = checked_layout(device, "splat_tiled", &entries, wgpu::ShaderStages::COMPUTE)?;
        let m = create_module(device, "splat_tiled", AtomStructure::Grid)?;
        let pipe = |entry: &str| {
            compute_pipeline(device, &format!("metasurf.splat_tiled.{entry}"), &[&l], &m, entry)
        };
        let bind = bind_entries(device, "metasurf.splats.tiled", &l, &entries);
        let scan = Scan::new(device, &tile_start, tiles + 1)?;
        Ok(Self {
            count: pipe("cs_count")?,
            scatter: pipe("cs_scatter")?,
            render: pipe("cs_render")?,
            bind,
            scan,
            tile_start,
            tile_fill,
            tiles,
            cap,
            n,
        })
    }

    pub fn encode(&self, enc: &mut wgpu::CommandEncoder, timer: &mut PassTimer) {
        timer.end_pass();
        enc.clear_buffer(&self.tile_start, 0, None);
        enc.clear_buffer(&self.tile_fill, 0, None);
        let b = &self.bind;
        encode_pipeline(enc, timer, "splats.count", &self.count, b, None, self.n);
        self.scan.encode(timer.compute_pass(enc, "splats.scan"));
        encode_pipeline(enc, timer, "splats.scatter", &self.scatter, b, None, self.n);
        encode_pipeline(enc, timer, "splats.tiles", &self.render, b, None, self.tiles * 256);
    }

    /// The splat–tile pairs of the frame last encoded (above `cap`, the tiles whose lists were
    /// cut walked every splat instead), on their way back without waiting, behind what is
    /// queued (a spare staging buffer reused where given).
    pub fn request_entries(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        spare: Option<wgpu::Buffer>,
    ) -> PendingRead {
        let enc = device.create_command_encoder(&Default::default());
        let at = self.tiles as u64 * 4; // the scan's sentinel: the total
        PendingRead::start_with(device, queue, enc, 4, spare, |enc, staging| {
            enc.copy_buffer_to_buffer(&self.tile_start, at, staging, 0, 4)
        })
    }
}
