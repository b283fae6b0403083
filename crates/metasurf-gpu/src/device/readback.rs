//! Reading GPU buffers back to the CPU (blocking: copy to a mappable staging buffer, submit, wait).
//!
//! How it works: [`read_ranges`] copies any number of buffer ranges into one staging buffer in one
//! submission and maps it once, so reading a whole particle state costs one round trip;
//! [`read_buffer`] and [`read_buffer_at`] read one range. [`PendingRead`] reads one range
//! without blocking the caller: the copy and the map are queued, and the bytes are collected
//! later (waiting then only for that submission), its staging buffer given back for reuse,
//! or left mapped for another thread to read ([`MappedRead`]).

use crate::error::GpuError;
use bytemuck::Pod;
use std::sync::atomic::{AtomicU64, Ordering};

/// Nanoseconds and count of the CPU's blocking waits for the GPU (all threads, whole process).
static WAITED_NS: AtomicU64 = AtomicU64::new(0);
static WAITS: AtomicU64 = AtomicU64::new(0);

/// How long (seconds) and how often the process has blocked waiting for the GPU so far, in
/// readbacks and explicit waits: the part of a loop's wall time that is the CPU idle behind
/// the GPU (or behind a sync point), as `render` reports it.
pub fn waited() -> (f64, u64) {
    (WAITED_NS.load(Ordering::Relaxed) as f64 * 1e-9, WAITS.load(Ordering::Relaxed))
}

/// Polls `device` with `poll`, adding the time to [`waited`].
pub fn wait_for(device: &wgpu::Device, poll: wgpu::PollType) -> Result<(), wgpu::PollError> {
    let t = std::time::Instant::now();
    let r = device.poll(poll).map(|_| ());
    WAITED_NS.fetch_add(t.elapsed().as_nanos() as u64, Ordering::Relaxed);
    WAITS.fetch_add(1, Ordering::Relaxed);
    r
}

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
    let raw = read_ranges(device, queue, &[(buffer, offset, bytes)], what)?;
    Ok(cast_vec(&raw[0]))
}

/// The bytes of each (buffer, byte offset, byte length) range (offsets and lengths multiples
/// of 4), read in one submission and one map.
pub fn read_ranges(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    ranges: &[(&wgpu::Buffer, u64, u64)],
    what: &str,
) -> Result<Vec<Vec<u8>>, GpuError> {
    // Each range starts at a multiple of 256 bytes of the staging buffer (copy alignment).
    let mut starts = Vec::with_capacity(ranges.len());
    let mut total = 0u64;
    for &(_, _, bytes) in ranges {
        starts.push(total);
        total += bytes.next_multiple_of(256);
    }
    if total == 0 {
        return Ok(ranges.iter().map(|_| Vec::new()).collect());
    }
    if ranges.len() > 1 && total > device.limits().max_buffer_size {
        // Too large for one staging buffer: one round trip per range (each fits a binding).
        return ranges
            .iter()
            .map(|&r| Ok(read_ranges(device, queue, &[r], what)?.remove(0)))
            .collect();
    }
    let staging = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("metasurf.readback"),
        size: total,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut enc = device.create_command_encoder(&Default::default());
    for (&(buffer, offset, bytes), &start) in ranges.iter().zip(&starts) {
        if bytes > 0 {
            enc.copy_buffer_to_buffer(buffer, offset, &staging, start, bytes.next_multiple_of(4));
        }
    }
    queue.submit([enc.finish()]);
    let (tx, rx) = std::sync::mpsc::channel();
    staging.slice(..).map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    wait_for(device, wgpu::PollType::wait_indefinitely())
        .map_err(|e| GpuError::readback(what, e))?;
    rx.recv().map_err(|e| GpuError::readback(what, e))?.map_err(|e| GpuError::readback(what, e))?;
    let view = staging.get_mapped_range(..).map_err(|e| GpuError::readback(what, e))?;
    let out = ranges
        .iter()
        .zip(&starts)
        .map(|(&(_, _, bytes), &start)| view[start as usize..(start + bytes) as usize].to_vec())
        .collect();
    drop(view);
    staging.unmap();
    Ok(out)
}

/// Bytes as a vector of `T` (the length a multiple of `T`'s size).
pub fn cast_vec<T: Pod>(bytes: &[u8]) -> Vec<T> {
    let n = bytes.len() / size_of::<T>();
    let mut out = vec![T::zeroed(); n];
    bytemuck::cast_slice_mut::<T, u8>(&mut out).copy_from_slice(&bytes[..n * size_of::<T>()]);
    out
}

/// One buffer range on its way to the CPU: copied into a staging buffer (a spare one reused
/// where given) whose map is requested behind the copy's submission.
#[derive(Debug)]
pub struct PendingRead {
    staging: wgpu::Buffer,
    submission: wgpu::SubmissionIndex,
    mapped: std::sync::mpsc::Receiver<Result<(), wgpu::BufferAsyncError>>,
    /// The map's outcome once [`Self::ready`] has taken it from the channel.
    done: Option<Result<(), wgpu::BufferAsyncError>>,
    bytes: u64,
}

impl PendingRead {
    /// Records the copy of `bytes` (a multiple of 4) of `src` from its start into `spare` (if
    /// it is large enough) or a new staging buffer, submits `enc`, and asks for the map.
    pub fn start(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        enc: wgpu::CommandEncoder,
        src: &wgpu::Buffer,
        bytes: u64,
        spare: Option<wgpu::Buffer>,
    ) -> Self {
        Self::start_with(device, queue, enc, bytes, spare, |enc, staging| {
            enc.copy_buffer_to_buffer(src, 0, staging, 0, bytes)
        })
    }

    /// [`Self::start`] with the copy into the staging buffer recorded by `copy` (a texture's,
    /// say), `bytes` long.
    pub fn start_with(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        mut enc: wgpu::CommandEncoder,
        bytes: u64,
        spare: Option<wgpu::Buffer>,
        copy: impl FnOnce(&mut wgpu::CommandEncoder, &wgpu::Buffer),
    ) -> Self {
        let staging = spare.filter(|b| b.size() >= bytes).unwrap_or_else(|| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("metasurf.readback.pending"),
                size: bytes,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        });
        copy(&mut enc, &staging);
        let submission = queue.submit([enc.finish()]);
        let (tx, mapped) = std::sync::mpsc::channel();
        staging.slice(..bytes).map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        Self { staging, submission, mapped, done: None, bytes }
    }

    /// Whether the bytes have arrived: polls the device once, never waits.
    pub fn ready(&mut self, device: &wgpu::Device) -> bool {
        if self.done.is_none() {
            let _ = device.poll(wgpu::PollType::Poll);
            self.done = self.mapped.try_recv().ok();
        }
        self.done.is_some()
    }

    /// The bytes, waiting for the copy's submission if they have not arrived (not for what
    /// was submitted after it), and the staging buffer, unmapped, for the next read.
    pub fn finish(
        mut self,
        device: &wgpu::Device,
        what: &str,
    ) -> Result<(Vec<u8>, wgpu::Buffer), GpuError> {
        self.wait(device, what)?;
        let view =
            self.staging.get_mapped_range(..self.bytes).map_err(|e| GpuError::readback(what, e))?;
        let out = view.to_vec();
        drop(view);
        self.staging.unmap();
        Ok((out, self.staging))
    }

    /// [`Self::finish`] without the copy: the staging buffer stays mapped, its bytes readable
    /// on any thread ([`MappedRead::with_bytes`]), and once the [`MappedRead`] is dropped it is
    /// unmapped and sent on `back` for the next reads.
    pub fn finish_mapped(
        mut self,
        device: &wgpu::Device,
        what: &str,
        back: std::sync::mpsc::Sender<wgpu::Buffer>,
    ) -> Result<MappedRead, GpuError> {
        self.wait(device, what)?;
        Ok(MappedRead { staging: self.staging, bytes: self.bytes, back })
    }

    /// Waits for the map (only for the copy's submission) unless it has arrived.
    fn wait(&mut self, device: &wgpu::Device, what: &str) -> Result<(), GpuError> {
        let result = match self.done.take().or_else(|| self.mapped.try_recv().ok()) {
            Some(r) => r,
            None => {
                let wait = wgpu::PollType::Wait {
                    submission_index: Some(self.submission.clone()),
                    timeout: None,
                };
                wait_for(device, wait).map_err(|e| GpuError::readback(what, e))?;
                self.mapped.recv().map_err(|e| GpuError::readback(what, e))?
            }
        };
        result.map_err(|e| GpuError::readback(what, e))
    }
}

/// A read's staging buffer, still mapped ([`PendingRead::finish_mapped`]): a worker thread can
/// read (encode, write) the bytes where they arrived instead of the caller copying them out
/// first. Dropped, it unmaps the buffer and sends it back for reuse.
#[derive(Debug)]
pub struct MappedRead {
    staging: wgpu::Buffer,
    bytes: u64,
    back: std::sync::mpsc::Sender<wgpu::Buffer>,
}

impl MappedRead {
    /// `f` of the bytes read.
    pub fn with_bytes<R>(&self, f: impl FnOnce(&[u8]) -> R) -> Result<R, GpuError> {
        let view = self
            .staging
            .get_mapped_range(..self.bytes)
            .map_err(|e| GpuError::readback("a mapped read", e))?;
        Ok(f(&view))
    }
}

impl Drop for MappedRead {
    fn drop(&mut self) {
        self.staging.unmap();
        // The owner may be gone (the renderer dropped first): the buffer is then freed.
        let _ = self.back.send(self.staging.clone());
    }
}
