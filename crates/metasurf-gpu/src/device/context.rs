//! The wgpu context: instance, adapter choice, device and queue, headless.
//!
//! How it works: every adapter of the Vulkan, Metal and DX12 back ends (or those `WGPU_BACKEND`
//! names) is listed; a discrete GPU is preferred, then integrated, virtual and CPU adapters (Mesa's
//! lavapipe), unless `METASURF_ADAPTER` names part of an adapter's name. The device is requested
//! with the adapter's own limits and, where offered, timestamp queries (per-pass GPU times) and
//! blendable 32-bit float targets (the raster neighbour search).

use crate::error::{DeviceError, GpuError};
use serde::Serialize;

/// What `metasurf info` prints about one adapter.
#[derive(Debug, Clone, Serialize)]
pub struct AdapterSummary {
    pub name: String,
    pub backend: String,
    pub device_type: String,
    pub driver: String,
    pub driver_info: String,
    pub timestamp_query: bool,
    pub float32_blendable: bool,
    pub max_storage_buffer_binding_size: u64,
    pub max_buffer_size: u64,
    pub max_storage_buffers_per_shader_stage: u32,
    pub features: Vec<String>,
}

/// A device and queue on the chosen adapter.
#[derive(Debug)]
pub struct GpuContext {
    pub instance: wgpu::Instance,
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    /// Timestamp queries are enabled.
    pub timestamps: bool,
    /// Rgba32Float render targets can be blended.
    pub float32_blend: bool,
}

fn instance() -> wgpu::Instance {
    instance_with(wgpu::InstanceDescriptor::new_without_display_handle())
}

/// An instance of the back ends [`GpuContext::new`] uses, for a window on `display` (the
/// viewer's; see [`GpuContext::for_surface`]).
pub fn instance_for_display(display: Box<dyn wgpu::wgt::WgpuHasDisplayHandle>) -> wgpu::Instance {
    instance_with(wgpu::InstanceDescriptor::new_with_display_handle(display))
}

fn instance_with(mut desc: wgpu::InstanceDescriptor) -> wgpu::Instance {
    desc.backends = wgpu::Backends::VULKAN | wgpu::Backends::METAL | wgpu::Backends::DX12;
    // wgpu validates every indirect call by default, in release builds too: before each
    // indirect dispatch it runs a one-workgroup dispatch that copies the arguments (zeroed past
    // the limits) with barriers around it, which would add up to five dispatches to every grid
    // build (`scan.rs`, whose indirect arguments the builds write). Every indirect argument
    // here is written by this crate's own shaders within the limits (build.wgsl's
    // `scan_groups`, mc.wgsl's `cs_args`, clamped to the triangle cap), so the check is off;
    // WGPU_VALIDATION_INDIRECT_CALL=1 turns it back on.
    desc.flags.remove(wgpu::InstanceFlags::VALIDATION_INDIRECT_CALL);
    wgpu::Instance::new(desc.with_env())
}

fn rank(t: wgpu::DeviceType) -> u32 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Cpu => 3,
        wgpu::DeviceType::Other => 4,
    }
}

fn summary(a: &wgpu::Adapter) -> AdapterSummary {
    let info = a.get_info();
    let f = a.features();
    let l = a.limits();
    AdapterSummary {
        name: info.name.clone(),
        backend: format!("{:?}", info.backend),
        device_type: format!("{:?}", info.device_type),
        driver: info.driver.clone(),
        driver_info: info.driver_info.clone(),
        timestamp_query: f.contains(wgpu::Features::TIMESTAMP_QUERY),
        float32_blendable: f.contains(wgpu::Features::FLOAT32_BLENDABLE),
        max_storage_buffer_binding_size: l.max_storage_buffer_binding_size,
        max_buffer_size: l.max_buffer_size,
        max_storage_buffers_per_shader_stage: l.max_storage_buffers_per_shader_stage,
        features: f.iter_names().map(|(n, _)| n.to_string()).collect(),
    }
}

/// Every adapter, in order of preference, and the index of the one [`GpuContext::new`] chooses.
pub fn list_adapters() -> (Vec<AdapterSummary>, Option<usize>) {
    let adapters = sorted_adapters(&instance());
    let chosen = choose(&adapters).ok();
    (adapters.iter().map(summary).collect(), chosen)
}

fn sorted_adapters(instance: &wgpu::Instance) -> Vec<wgpu::Adapter> {
    let mut adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
    adapters.sort_by_key(|a| rank(a.get_info().device_type));
    adapters
}

fn choose(adapters: &[wgpu::Adapter]) -> Result<usize, GpuError> {
    if adapters.is_empty() {
        return Err(DeviceError::NoAdapter.into());
    }
    match std::env::var("METASURF_ADAPTER") {
        Ok(want) if !want.is_empty() => {
            let w = want.to_lowercase();
            adapters
                .iter()
                .position(|a| a.get_info().name.to_lowercase().contains(&w))
                .ok_or(DeviceError::NoMatchingAdapter(want).into())
        }
        _ => Ok(0),
    }
}

impl GpuContext {
    /// Opens the preferred adapter (see the module docs).
    pub fn new() -> Result<Self, GpuError> {
        Self::for_surface(instance(), None)
    }

    /// [`Self::new`] on `instance`, among the adapters that can present to `surface` where one
    /// is given (a window's, made from the same instance).
    pub fn for_surface(
        instance: wgpu::Instance,
        surface: Option<&wgpu::Surface<'_>>,
    ) -> Result<Self, GpuError> {
        let mut adapters = sorted_adapters(&instance);
        if let Some(surface) = surface {
            adapters.retain(|a| a.is_surface_supported(surface));
        }
        let k = choose(&adapters)?;
        let adapter = adapters.swap_remove(k);
        let info = adapter.get_info();
        let available = adapter.features();
        let wanted = wgpu::Features::TIMESTAMP_QUERY | wgpu::Features::FLOAT32_BLENDABLE;
        let features = available & wanted;
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("metasurf.device"),
            required_features: features,
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|source| {
            GpuError::from(DeviceError::RequestDevice { adapter: info.name.clone(), source })
        })?;
        Ok(Self {
            instance,
            adapter,
            device,
            queue,
            timestamps: features.contains(wgpu::Features::TIMESTAMP_QUERY),
            float32_blend: features.contains(wgpu::Features::FLOAT32_BLENDABLE),
            info,
        })
    }

    /// "name (backend, type)" for logs and reports.
    pub fn describe(&self) -> String {
        format!("{} ({:?}, {:?})", self.info.name, self.info.backend, self.info.device_type)
    }
}
