//! Reading GPU buffers back to the CPU (blocking: copy to a mappable staging buffer, submit, wait).

use crate::error::GpuError;
use bytemuck::Pod;

/// Copies `count` elements of `T` from the start of `buffer` to the CPU (waits for the GPU).
pub fn read_buffer<T: Pod>(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    buffer: &wgpu::Buffer,
    count: usize,
    what: &str,
) -> Result<Vec<T>, GpuError> {
    read_buffer_at(device, queue, buffer, 0, count, what)
}

/// [`read_buffer`] from byte `offset` (a multiple of 4).
pub fn read_buffer_at<T: Pod>(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    buffer: &wgpu::Buffer,
    offset: u64,
    count: usize,
    what: &str,
) -> Result<Vec<T>, GpuError> {
    let bytes = (count * size_of::<T>()) as u64;
    if bytes == 0 {
        return Ok(Vec::new());
    }
    let size = bytes.next_multiple_of(4);
    let staging = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("metasurf.readback"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut enc = device.create_command_encoder(&Default::default());
    enc.copy_buffer_to_buffer(buffer, offset, &staging, 0, size);
    queue.submit([enc.finish()]);
    let (tx, rx) = std::sync::mpsc::channel();
    staging.slice(..).map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    let what = what.to_string();
    device
        .poll(wgpu::PollType::wait_indefinitely())
        .map_err(|e| GpuError::readback(what.clone(), e))?;
    rx.recv()
        .map_err(|e| GpuError::readback(what.clone(), e))?
        .map_err(|e| GpuError::readback(what.clone(), e))?;
    let view = staging.get_mapped_range(..).map_err(|e| GpuError::readback(what.clone(), e))?;
    let mut out = vec![T::zeroed(); count];
    bytemuck::cast_slice_mut::<T, u8>(&mut out).copy_from_slice(&view[..bytes as usize]);
    drop(view);
    staging.unmap();
    Ok(out)
}
