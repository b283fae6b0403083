//! Putting pictures on screen: the renderers' image buffers into the viewer's frame texture
//! (`fs_compose`, one picture or two side by side), and the frame texture onto a window's
//! surface (`fs_present`).
//!
//! How it works: both are one full-screen triangle of `shaders/display.wgsl`, with wgpu's
//! layouts derived from the shader. The frame texture is RGBA8 holding sRGB-encoded values,
//! exactly the bytes `metasurf render` writes to its PNGs, so a screenshot of it is comparable
//! with `render`'s picture; egui draws its panels over it. Presenting copies it to the window,
//! decoding sRGB first where the window's format would encode it again.

use crate::ViewerError;
use metasurf_gpu::device::{uniform, write, PendingRead};

/// The frame texture's format.
pub const FRAME_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

const SHADER: &str = include_str!("shaders/display.wgsl");

#[repr(C)]
#[derive(Debug, Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct DisplayParams {
    width: u32,
    height: u32,
    split: u32,
    decode_srgb: u32,
    x0: u32,
    y0: u32,
    _pad: [u32; 2],
}

/// The compose pipeline and its uniform.
#[derive(Debug)]
pub struct Compose {
    pipeline: wgpu::RenderPipeline,
    params: wgpu::Buffer,
}

impl Compose {
    pub fn new(device: &wgpu::Device) -> Self {
        let pipeline = pipeline(device, "fs_compose", FRAME_FORMAT);
        let params = uniform(device, "metasurf.view.compose", &DisplayParams::default());
        Self { pipeline, params }
    }

    /// Draws picture `a` (or `a` left of its column `split` and `b` right of it) into `target`
    /// (a view of [`FRAME_FORMAT`]) at `area` = (x0, y0, width, height), the pictures' size.
    pub fn encode(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        enc: &mut wgpu::CommandEncoder,
        target: &wgpu::TextureView,
        (x0, y0, width, height): (u32, u32, u32, u32),
        a: &wgpu::Buffer,
        b: Option<(&wgpu::Buffer, u32)>,
    ) {
        let (b, split) = b.unwrap_or((a, u32::MAX));
        let p = DisplayParams { width, height, split, decode_srgb: 0, x0, y0, _pad: [0; 2] };
        write(queue, &self.params, &[p]);
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("metasurf.view.compose"),
            layout: &self.pipeline.get_bind_group_layout(0),
            entries: &[
                entry(0, self.params.as_entire_binding()),
                entry(1, a.as_entire_binding()),
                entry(2, b.as_entire_binding()),
            ],
        });
        draw(enc, &self.pipeline, &bind, target, "metasurf.view.compose");
    }
}

/// The present pipeline for one surface format.
#[derive(Debug)]
pub struct Present {
    pipeline: wgpu::RenderPipeline,
    params: wgpu::Buffer,
}

impl Present {
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> Self {
        let pipeline = pipeline(device, "fs_present", format);
        let p = DisplayParams { decode_srgb: u32::from(format.is_srgb()), ..Default::default() };
        let params = uniform(device, "metasurf.view.present", &p);
        Self { pipeline, params }
    }

    /// Copies `frame` (the frame texture's view) onto `target` (the window's, same size).
    pub fn encode(
        &self,
        device: &wgpu::Device,
        enc: &mut wgpu::CommandEncoder,
        frame: &wgpu::TextureView,
        target: &wgpu::TextureView,
    ) {
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("metasurf.view.present"),
            layout: &self.pipeline.get_bind_group_layout(0),
            entries: &[
                entry(0, self.params.as_entire_binding()),
                entry(3, wgpu::BindingResource::TextureView(frame)),
            ],
        });
        draw(enc, &self.pipeline, &bind, target, "metasurf.view.present");
    }
}

/// The frame texture: what the viewer shows, with egui's panels, and what screenshots read.
pub fn frame_texture(device: &wgpu::Device, (width, height): (u32, u32)) -> wgpu::Texture {
    device.create_texture(&wgpu::TextureDescriptor {
        label: Some("metasurf.view.frame"),
        size: wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: FRAME_FORMAT,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT
            | wgpu::TextureUsages::TEXTURE_BINDING
            | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    })
}

/// Reads the frame texture back as RGBA8 rows (waits for the GPU).
pub fn read_frame(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    frame: &wgpu::Texture,
) -> Result<Vec<u8>, ViewerError> {
    let (w, h) = (frame.width(), frame.height());
    let row = 4 * w;
    let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    let padded = row.div_ceil(align) * align;
    let enc = device.create_command_encoder(&Default::default());
    let bytes = u64::from(padded) * u64::from(h);
    let read = PendingRead::start_with(device, queue, enc, bytes, None, |enc, staging| {
        let layout = wgpu::TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some(padded),
            rows_per_image: Some(h),
        };
        let to = wgpu::TexelCopyBufferInfo { buffer: staging, layout };
        enc.copy_texture_to_buffer(frame.as_image_copy(), to, frame.size());
    });
    let (padded_rows, _) = read.finish(device, "the frame")?;
    Ok(padded_rows
        .chunks_exact(padded as usize)
        .flat_map(|r| &r[..row as usize])
        .copied()
        .collect())
}

fn entry(binding: u32, resource: wgpu::BindingResource<'_>) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry { binding, resource }
}

fn pipeline(
    device: &wgpu::Device,
    fragment: &str,
    format: wgpu::TextureFormat,
) -> wgpu::RenderPipeline {
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("metasurf.view.display"),
        source: wgpu::ShaderSource::Wgsl(SHADER.into()),
    });
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(fragment),
        layout: None,
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs_main"),
            compilation_options: Default::default(),
            buffers: &[],
        },
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some(fragment),
            compilation_options: Default::default(),
            targets: &[Some(format.into())],
        }),
        primitive: Default::default(),
        depth_stencil: None,
        multisample: Default::default(),
        multiview_mask: None,
        cache: None,
    })
}

fn draw(
    enc: &mut wgpu::CommandEncoder,
    pipeline: &wgpu::RenderPipeline,
    bind: &wgpu::BindGroup,
    target: &wgpu::TextureView,
    label: &str,
) {
    let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some(label),
        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
            view: target,
            depth_slice: None,
            resolve_target: None,
            ops: wgpu::Operations {
                load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                store: wgpu::StoreOp::Store,
            },
        })],
        depth_stencil_attachment: None,
        timestamp_writes: None,
        occlusion_query_set: None,
        multiview_mask: None,
    });
    pass.set_pipeline(pipeline);
    pass.set_bind_group(0, bind, &[]);
    pass.draw(0..3, 0..1);
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_display_shader_parses_and_validates() {
        let module = naga::front::wgsl::parse_str(super::SHADER).expect("display.wgsl parses");
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .expect("display.wgsl validates");
    }
}
