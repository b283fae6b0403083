//! GPU buffers and textures: storage, uniform and render-target resources, uploads, and the
//! f64 ↔ vec4<f32> conversions between the CPU reference's vectors and the GPU's buffers.

use bytemuck::Pod;
use wgpu::util::DeviceExt;

/// A storage buffer of `bytes` (at least 16) that can be copied from and to.
pub fn storage(device: &wgpu::Device, label: &str, bytes: u64) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: bytes.max(16).next_multiple_of(16),
        usage: wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// A storage buffer holding `data`.
pub fn storage_init<T: Pod>(device: &wgpu::Device, label: &str, data: &[T]) -> wgpu::Buffer {
    let mut bytes = bytemuck::cast_slice::<T, u8>(data).to_vec();
    bytes.resize(bytes.len().max(16).next_multiple_of(16), 0);
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: &bytes,
        usage: wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST,
    })
}

/// A uniform buffer holding `value`.
pub fn uniform<T: Pod>(device: &wgpu::Device, label: &str, value: &T) -> wgpu::Buffer {
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: bytemuck::bytes_of(value),
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
    })
}

/// Writes `data` at the start of `buffer`.
pub fn write<T: Pod>(queue: &wgpu::Queue, buffer: &wgpu::Buffer, data: &[T]) {
    let bytes = bytemuck::cast_slice::<T, u8>(data);
    if bytes.len().is_multiple_of(4) && !bytes.is_empty() {
        queue.write_buffer(buffer, 0, bytes);
    }
}

/// f64 vectors as vec4<f32> (w = 0).
pub fn vec4s(v: &[glam::DVec3]) -> Vec<[f32; 4]> {
    v.iter().map(|p| [p.x as f32, p.y as f32, p.z as f32, 0.0]).collect()
}

/// f64 vectors as vec4<f32> with `w[k]` in w (the packed buffers: force and σ, normal and
/// curvature, target and moved).
pub fn vec4s_with(v: &[glam::DVec3], w: &[f64]) -> Vec<[f32; 4]> {
    v.iter().zip(w).map(|(p, &w)| [p.x as f32, p.y as f32, p.z as f32, w as f32]).collect()
}

/// vec4<f32> back to f64 vectors (w dropped).
pub fn dvec3s(v: &[[f32; 4]]) -> Vec<glam::DVec3> {
    v.iter().map(|p| glam::DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64)).collect()
}

/// A 2-D render target that shaders can also read.
pub fn texture(
    device: &wgpu::Device,
    label: &str,
    (width, height): (u32, u32),
    format: wgpu::TextureFormat,
) -> wgpu::TextureView {
    device
        .create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size: wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        })
        .create_view(&Default::default())
}
