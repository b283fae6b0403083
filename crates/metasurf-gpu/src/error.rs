//! Errors of the GPU crate, one enum per stage (device, shader, surface, render, images), combined
//! into [`GpuError`].

use thiserror::Error;

/// The device and its resources.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum DeviceError {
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
    /// A buffer larger than the adapter's storage-binding limit (wgpu would panic on it).
    #[error("{what} need a storage binding of {need} bytes; the adapter allows {limit}")]
    BindingTooLarge { what: String, need: u64, limit: u64 },
}

/// Composing WGSL sources.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ShaderError {
    #[error("no shader named {0}")]
    UnknownPass(String),
    #[error("{file}.wgsl line {line}: unknown module {module}")]
    UnknownModule { file: String, line: usize, module: String },
    #[error(
        "{pass}.wgsl declares {wgsl} at group 0, binding {binding}, where the pass binds {rust}"
    )]
    BindingName { pass: String, binding: u32, wgsl: String, rust: &'static str },
    #[error("shader {pass}: the atom structure {structure} has no GPU lookup")]
    NoGpuLookup { pass: String, structure: &'static str },
}

/// The surface-particle system.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SurfaceError {
    #[error("a GPU surface needs at least one particle")]
    NoParticles,
    #[error("state has {state} particles, the GPU system {gpu}")]
    CountMismatch { state: usize, gpu: u32 },
    #[error("the atom structure {0} runs on the CPU only (the GPU has grid, inverted-hash and traditional-hash)")]
    CpuOnlyStructure(&'static str),
    #[error("{0} sizes the particle buffers or grids: it takes a new surface (restart), not a live change")]
    NotLive(&'static str),
    #[error("a batch of surface steps begun for {0} was given one more")]
    BatchFull(u32),
}

/// The GPU fluid (`fluid.rs`).
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum FluidError {
    #[error("a GPU fluid needs at least one atom")]
    NoAtoms,
    #[error("the GPU fluid takes at most {max} attractors ({given} given)")]
    TooManyWells { given: usize, max: usize },
    #[error("scene {0}: the atoms stay on the GPU only for [sph] scenes with solver = \"pbf\"")]
    NotPbf(String),
    #[error(
        "the surface reads the GPU fluid's atoms through the atom grid (--atoms grid), not {0}"
    )]
    NeedsAtomGrid(&'static str),
    #[error("the GPU fluid's atom ids read back are not a permutation of 0..{1} (id {0} out of range or repeated)")]
    BadIds(u32, usize),
    #[error("{m} atoms are too many for one GPU fluid on this device: their neighbour lists (at least {} slots of 4 bytes an atom) pass its storage binding limit of {limit} bytes; at most {most} atoms fit", crate::fluid::MIN_NEIGHBOURS)]
    TooManyAtoms { m: u32, most: u64, limit: u64 },
}

/// The renderers.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum RenderError {
    #[error("rendering needs the GPU atom grid (--atoms grid): the ray tracer marches it")]
    NeedsAtomGrid,
    #[error("image size {width}x{height} is not 1..8192")]
    ImageSize { width: u32, height: u32 },
    #[error("marching-cubes resolution {res} is not 2..1024")]
    McResolution { res: u32 },
    #[error("{0} was not built before encoding")]
    NotBuilt(&'static str),
}

/// Comparing images.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ImageError {
    #[error("{what} needs images of one size, got {a:?} and {b:?}")]
    SizeMismatch { what: &'static str, a: (u32, u32), b: (u32, u32) },
}

#[derive(Debug, Error)]
#[non_exhaustive]
pub enum GpuError {
    /// The scene (its file, or the atoms it asks for) before anything reaches the GPU.
    #[error(transparent)]
    Scene(#[from] metasurf_core::scene::SceneError),
    #[error(transparent)]
    Device(#[from] DeviceError),
    #[error(transparent)]
    Shader(#[from] ShaderError),
    #[error(transparent)]
    Surface(#[from] SurfaceError),
    #[error(transparent)]
    Fluid(#[from] FluidError),
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error(transparent)]
    Image(#[from] ImageError),
}

impl GpuError {
    /// A wgpu object that failed validation at creation.
    pub fn create(what: impl Into<String>, message: impl std::fmt::Display) -> Self {
        DeviceError::Create { what: what.into(), message: message.to_string() }.into()
    }

    /// A read-back that failed.
    pub fn readback(what: impl Into<String>, message: impl std::fmt::Display) -> Self {
        DeviceError::Readback { what: what.into(), message: message.to_string() }.into()
    }
}
