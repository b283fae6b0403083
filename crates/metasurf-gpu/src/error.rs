//! Errors of the GPU crate.

use thiserror::Error;

#[derive(Debug, Error)]
#[non_exhaustive]
pub enum GpuError {
    #[error("no GPU adapter found (on a machine without a GPU install Mesa's lavapipe: apt-get install -y mesa-vulkan-drivers)")]
    NoAdapter,
    #[error("no adapter matches METASURF_ADAPTER={0:?}; `metasurf info` lists the adapters")]
    NoMatchingAdapter(String),
    #[error("requesting a device from {adapter}: {source}")]
    RequestDevice { adapter: String, source: wgpu::RequestDeviceError },
    #[error("creating {what}: {message}")]
    Create { what: String, message: String },
    #[error("reading back {what}: {message}")]
    Readback { what: String, message: String },
    #[error("{0}")]
    Invalid(String),
}
