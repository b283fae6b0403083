//! Pipelines and what they bind: bind-group layouts from binding kinds, bind groups, compute and
//! render pipelines created inside validation error scopes (so a shader error names the pass),
//! dispatch sizes, and the render states the raster passes share.

use crate::error::{DeviceError, GpuError};

pub const WG: u32 = 256;

/// How a binding is used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Uniform,
    Read,
    ReadWrite,
    /// An unfilterable float texture read with textureLoad.
    Texture,
}

/// A bind-group layout whose binding k has kind `kinds[k]`.
fn layout(
    device: &wgpu::Device,
    label: &str,
    kinds: &[Kind],
    visibility: wgpu::ShaderStages,
) -> wgpu::BindGroupLayout {
    let entries: Vec<_> = kinds
        .iter()
        .enumerate()
        .map(|(k, kind)| wgpu::BindGroupLayoutEntry {
            binding: k as u32,
            visibility,
            ty: match kind {
                Kind::Uniform => wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                Kind::Read | Kind::ReadWrite => wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Storage { read_only: *kind == Kind::Read },
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                Kind::Texture => wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Float { filterable: false },
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
            },
            count: None,
        })
        .collect();
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries: &entries,
    })
}

/// One binding of a pass: the name of its WGSL variable, how the pass uses it, and the resource.
/// A pass lists its bindings in WGSL order (binding k is the k-th entry); the stage that takes
/// them checks the names against the shader (`shader::check_bindings`), so a buffer bound to the
/// wrong slot is an error naming both, not a silent mix-up.
#[derive(Debug, Clone)]
pub struct Entry<'a> {
    pub name: &'static str,
    pub kind: Kind,
    pub resource: wgpu::BindingResource<'a>,
}

impl<'a> Entry<'a> {
    pub fn uniform(name: &'static str, b: &'a wgpu::Buffer) -> Self {
        Self { name, kind: Kind::Uniform, resource: b.as_entire_binding() }
    }

    pub fn read(name: &'static str, b: &'a wgpu::Buffer) -> Self {
        Self { name, kind: Kind::Read, resource: b.as_entire_binding() }
    }

    pub fn read_write(name: &'static str, b: &'a wgpu::Buffer) -> Self {
        Self { name, kind: Kind::ReadWrite, resource: b.as_entire_binding() }
    }

    /// An unfilterable float texture read with textureLoad.
    pub fn texture(name: &'static str, v: &'a wgpu::TextureView) -> Self {
        Self { name, kind: Kind::Texture, resource: wgpu::BindingResource::TextureView(v) }
    }
}

/// The layout of `entries` (binding k = entry k).
pub fn layout_for(
    device: &wgpu::Device,
    label: &str,
    entries: &[Entry],
    visibility: wgpu::ShaderStages,
) -> wgpu::BindGroupLayout {
    let kinds: Vec<Kind> = entries.iter().map(|e| e.kind).collect();
    layout(device, label, &kinds, visibility)
}

/// A bind group of `entries` (binding k = entry k) for `layout`.
pub fn bind_entries(
    device: &wgpu::Device,
    label: &str,
    layout: &wgpu::BindGroupLayout,
    entries: &[Entry],
) -> wgpu::BindGroup {
    let entries: Vec<_> = entries
        .iter()
        .enumerate()
        .map(|(k, e)| wgpu::BindGroupEntry { binding: k as u32, resource: e.resource.clone() })
        .collect();
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(label),
        layout,
        entries: &entries,
    })
}

/// A compute pipeline for `entry` of `module` over `layouts`, in an error scope.
pub fn compute_pipeline(
    device: &wgpu::Device,
    label: &str,
    layouts: &[&wgpu::BindGroupLayout],
    module: &wgpu::ShaderModule,
    entry: &str,
) -> Result<wgpu::ComputePipeline, GpuError> {
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let layouts: Vec<Option<&wgpu::BindGroupLayout>> = layouts.iter().map(|l| Some(*l)).collect();
    let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(label),
        bind_group_layouts: &layouts,
        immediate_size: 0,
    });
    let p = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(label),
        layout: Some(&pl),
        module,
        entry_point: Some(entry),
        compilation_options: Default::default(),
        cache: None,
    });
    if let Some(e) = pollster::block_on(scope.pop()) {
        return Err(GpuError::create(label, e));
    }
    Ok(p)
}

/// Workgroups for `threads` invocations of 256, split over x and y when above 65535.
pub fn groups(threads: u32) -> (u32, u32) {
    let g = threads.div_ceil(WG).max(1);
    if g <= 65535 {
        (g, 1)
    } else {
        let y = g.div_ceil(65535);
        (g.div_ceil(y), y)
    }
}

pub fn dispatch(pass: &mut wgpu::ComputePass, threads: u32) {
    let (x, y) = groups(threads);
    pass.dispatch_workgroups(x, y, 1);
}

pub fn render_pipeline(
    device: &wgpu::Device,
    label: &str,
    bgl: &wgpu::BindGroupLayout,
    module: &wgpu::ShaderModule,
    entries: (&str, &str),
    topology: wgpu::PrimitiveTopology,
    targets: &[Option<wgpu::ColorTargetState>],
    depth: Option<wgpu::DepthStencilState>,
) -> Result<wgpu::RenderPipeline, GpuError> {
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(label),
        bind_group_layouts: &[Some(bgl)],
        immediate_size: 0,
    });
    let p = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(label),
        layout: Some(&pl),
        vertex: wgpu::VertexState {
            module,
            entry_point: Some(entries.0),
            compilation_options: Default::default(),
            buffers: &[],
        },
        primitive: wgpu::PrimitiveState { topology, ..Default::default() },
        depth_stencil: depth,
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module,
            entry_point: Some(entries.1),
            compilation_options: Default::default(),
            targets,
        }),
        multiview_mask: None,
        cache: None,
    });
    if let Some(e) = pollster::block_on(scope.pop()) {
        return Err(GpuError::create(label, e));
    }
    Ok(p)
}

/// A Depth32Float test: `write` the depth or only compare against it.
pub fn depth_test(write: bool, compare: wgpu::CompareFunction) -> wgpu::DepthStencilState {
    wgpu::DepthStencilState {
        format: wgpu::TextureFormat::Depth32Float,
        depth_write_enabled: Some(write),
        depth_compare: Some(compare),
        stencil: Default::default(),
        bias: Default::default(),
    }
}

/// A colour target, replaced or (`additive`) summed by the blender.
pub fn color_target(format: wgpu::TextureFormat, additive: bool) -> Option<wgpu::ColorTargetState> {
    let add = wgpu::BlendComponent {
        src_factor: wgpu::BlendFactor::One,
        dst_factor: wgpu::BlendFactor::One,
        operation: wgpu::BlendOperation::Add,
    };
    Some(wgpu::ColorTargetState {
        format,
        blend: additive.then_some(wgpu::BlendState { color: add, alpha: add }),
        write_mask: wgpu::ColorWrites::ALL,
    })
}

/// A colour attachment cleared to `clear` and stored.
pub fn cleared(
    view: &wgpu::TextureView,
    clear: wgpu::Color,
) -> Option<wgpu::RenderPassColorAttachment<'_>> {
    Some(wgpu::RenderPassColorAttachment {
        view,
        depth_slice: None,
        resolve_target: None,
        ops: wgpu::Operations { load: wgpu::LoadOp::Clear(clear), store: wgpu::StoreOp::Store },
    })
}

/// A depth attachment loaded by `load` and stored (or `keep` = false: discarded after the pass).
pub fn depth_attachment(
    view: &wgpu::TextureView,
    load: wgpu::LoadOp<f32>,
    keep: bool,
) -> Option<wgpu::RenderPassDepthStencilAttachment<'_>> {
    let store = if keep { wgpu::StoreOp::Store } else { wgpu::StoreOp::Discard };
    Some(wgpu::RenderPassDepthStencilAttachment {
        view,
        depth_ops: Some(wgpu::Operations { load, store }),
        stencil_ops: None,
    })
}

/// Fails with [`DeviceError::BindingTooLarge`] where a storage binding of `need` bytes exceeds the
/// device's limit (wgpu would panic on it); `what` says what the bytes are for.
pub fn check_binding(
    device: &wgpu::Device,
    what: impl FnOnce() -> String,
    need: u64,
) -> Result<(), GpuError> {
    let limit = device.limits().max_storage_buffer_binding_size;
    if need > limit {
        return Err(DeviceError::BindingTooLarge { what: what(), need, limit }.into());
    }
    Ok(())
}
