//! metasurf's GPU solver: the surface-particle loop of "Point-Based Visualization of Metaballs on
//! a GPU" (GPU Gems 3, ch. 7) as wgpu compute and render passes, checked against the CPU
//! reference in metasurf_core, module for module.
//!
//! How it works: [`device`] opens a headless device (a discrete GPU preferred, Mesa's lavapipe
//! where there is none) and holds what every pass uses: buffers, pipelines, read-back, timestamp
//! timing and the WGSL `#import` splicer. [`surface::GpuSurfaceParticles`] holds the particle
//! buffers and one struct per step (`surface/<step>.rs` with `shaders/surface/<step>.wgsl`, the
//! names of `metasurf_core::surface`). Atoms reach the GPU three ways ([`atoms`]: the
//! [`AtomStructure`] choice), through the GPU-built [`grid`] or the chapter's CPU-built hashes,
//! and σ and the repulsion force find neighbours through the exact particle grid or the
//! chapter's raster method ([`surface::NeighbourSearch`]). [`render`] draws the surface (splats,
//! marching cubes, ray tracing), [`compare`] measures images against each other, [`sim`] drives a
//! whole scene and [`bench`] times every pass.

pub mod atoms;
pub mod bench;
pub mod compare;
pub mod device;
pub mod error;
pub mod fluid;
pub mod gpu_data;
pub mod grid;
pub mod live;
pub mod render;
pub mod scan;
pub mod sim;
pub mod surface;

pub use device::context::GpuContext;
pub use error::GpuError;
pub use metasurf_core::atoms::AtomStructure;
pub use surface::{GpuOptions, GpuSurfaceParticles, NeighbourSearch, Pass};
