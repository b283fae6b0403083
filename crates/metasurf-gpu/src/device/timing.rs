//! GPU time per pass from timestamp queries.
//!
//! How it works: each timed pass takes two queries (beginning and end of pass) from one query set;
//! after the step the set is resolved into a buffer, read back, and the differences are scaled by
//! the queue's timestamp period. Without the TIMESTAMP_QUERY feature every call is a no-op and
//! [`PassTimer::read`] returns nothing.

use crate::error::GpuError;

/// (pass, ms) of one step, in pass order, passes of one name summed.
pub type PassTimes = Vec<(&'static str, f64)>;

#[derive(Debug)]
pub struct PassTimer {
    set: Option<wgpu::QuerySet>,
    resolve: Option<wgpu::Buffer>,
    names: Vec<&'static str>,
    cap: u32,
    period_ns: f64,
    /// The compute pass open on the caller's encoder (see [`Self::compute_pass`]), and whether
    /// it is a timed one (which no later dispatch shares).
    open: Option<(wgpu::ComputePass<'static>, bool)>,
}

impl PassTimer {
    pub fn new(device: &wgpu::Device, queue: &wgpu::Queue, enabled: bool, cap: u32) -> Self {
        let set = enabled.then(|| {
            device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("metasurf.timer.queries"),
                ty: wgpu::QueryType::Timestamp,
                count: 2 * cap,
            })
        });
        let resolve = enabled.then(|| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("metasurf.timer.resolve"),
                size: 16 * cap as u64,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            })
        });
        Self {
            set,
            resolve,
            names: Vec::new(),
            cap,
            period_ns: queue.get_timestamp_period() as f64,
            open: None,
        }
    }

    pub fn enabled(&self) -> bool {
        self.set.is_some()
    }

    /// Forgets the passes of the last step.
    pub fn begin(&mut self) {
        self.names.clear();
    }

    fn next(&mut self, name: &'static str) -> Option<u32> {
        self.set.as_ref()?;
        if self.names.len() as u32 >= self.cap {
            return None;
        }
        self.names.push(name);
        Some(self.names.len() as u32 - 1)
    }

    /// A compute pass for the dispatches of the stage `name` on `enc`: a pass of its own, timed,
    /// when timestamps are on; otherwise the pass already open on `enc`, or a new one, which
    /// the following stages share until [`Self::end_pass`]. On an NVIDIA H200 (Vulkan, wgpu 30,
    /// `examples/record_cost.rs`, 2026-12-23) a dispatch in a pass of its own cost 7.4–10.4 µs
    /// of CPU recording and 12–13 µs more GPU time than one among 200 in one pass, and the
    /// submission 130 µs instead of 21–38 µs; wgpu orders the dispatches within a pass as it
    /// orders passes (each dispatch is a usage scope). The pass holds `enc` locked: before any
    /// other command on it (a copy, a clear, a render pass, `finish`) call [`Self::end_pass`]
    /// (`resolve` and `render_pass` do).
    pub fn compute_pass(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        name: &'static str,
    ) -> &mut wgpu::ComputePass<'static> {
        let k = self.next(name);
        let writes = match (k, &self.set) {
            (Some(k), Some(set)) => Some(wgpu::ComputePassTimestampWrites {
                query_set: set,
                beginning_of_pass_write_index: Some(2 * k),
                end_of_pass_write_index: Some(2 * k + 1),
            }),
            _ => None,
        };
        let timed = writes.is_some();
        if timed || self.open.as_ref().is_none_or(|(_, t)| *t) {
            // Ends the open one first: the encoder takes one pass at a time.
            self.open = None;
        }
        let (pass, _) = self.open.get_or_insert_with(|| {
            let desc = wgpu::ComputePassDescriptor { label: Some(name), timestamp_writes: writes };
            (enc.begin_compute_pass(&desc).forget_lifetime(), timed)
        });
        pass
    }

    /// Ends the compute pass open on the caller's encoder, if any.
    pub fn end_pass(&mut self) {
        self.open = None;
    }

    /// Begins a render pass labelled `name` with these attachments, timed when timestamps are on.
    pub fn render_pass<'e>(
        &mut self,
        enc: &'e mut wgpu::CommandEncoder,
        name: &'static str,
        color_attachments: &[Option<wgpu::RenderPassColorAttachment<'_>>],
        depth_stencil_attachment: Option<wgpu::RenderPassDepthStencilAttachment<'_>>,
    ) -> wgpu::RenderPass<'e> {
        self.end_pass();
        let timestamp_writes = self.render_writes(name);
        enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some(name),
            color_attachments,
            depth_stencil_attachment,
            timestamp_writes,
            occlusion_query_set: None,
            multiview_mask: None,
        })
    }

    /// Timestamp writes for a render pass named `name`.
    pub fn render_writes(
        &mut self,
        name: &'static str,
    ) -> Option<wgpu::RenderPassTimestampWrites<'_>> {
        let k = self.next(name)?;
        Some(wgpu::RenderPassTimestampWrites {
            query_set: self.set.as_ref()?,
            beginning_of_pass_write_index: Some(2 * k),
            end_of_pass_write_index: Some(2 * k + 1),
        })
    }

    /// Ends the open pass and resolves this step's queries (call once, at the end of the
    /// encoder).
    pub fn resolve(&mut self, enc: &mut wgpu::CommandEncoder) {
        self.end_pass();
        if let (Some(set), Some(buf)) = (&self.set, &self.resolve) {
            let n = 2 * self.names.len() as u32;
            if n > 0 {
                enc.resolve_query_set(set, 0..n, buf, 0);
            }
        }
    }

    /// (pass, milliseconds) of the last resolved step, in pass order; passes of the same name
    /// are summed.
    pub fn read(&self, device: &wgpu::Device, queue: &wgpu::Queue) -> Result<PassTimes, GpuError> {
        Ok(self.read_with_span(device, queue)?.0)
    }

    /// [`Self::read`], and the span from the first pass's beginning to the last one's end in ms
    /// (the gaps between the passes included; 0 when nothing was timed).
    pub fn read_with_span(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
    ) -> Result<(PassTimes, f64), GpuError> {
        let Some(buf) = &self.resolve else { return Ok((Vec::new(), 0.0)) };
        if self.names.is_empty() {
            return Ok((Vec::new(), 0.0));
        }
        let raw: Vec<u64> =
            crate::device::read_buffer(device, queue, buf, 2 * self.names.len(), "timestamps")?;
        let span = raw[raw.len() - 1].saturating_sub(raw[0]) as f64 * self.period_ns * 1e-6;
        let mut out: Vec<(&'static str, f64)> = Vec::new();
        for (k, name) in self.names.iter().enumerate() {
            let ms = raw[2 * k + 1].saturating_sub(raw[2 * k]) as f64 * self.period_ns * 1e-6;
            match out.iter_mut().find(|(n, _)| n == name) {
                Some(e) => e.1 += ms,
                None => out.push((name, ms)),
            }
        }
        Ok((out, span))
    }
}
