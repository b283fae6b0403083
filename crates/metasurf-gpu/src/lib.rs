//! metasurf's GPU solver: the surface-particle loop of "Point-Based Visualization of Metaballs on
//! a GPU" (GPU Gems 3, ch. 7) as wgpu compute and render passes, checked against the CPU
//! reference in metasurf_core::surface.
//!
//! How it works: [`context::GpuContext`] opens a headless device (a discrete GPU preferred, Mesa's
//! lavapipe where there is none). [`system::GpuSurface`] holds the particle buffers and one struct
//! per pass (`passes/`), each with its own WGSL file (`shaders/`, shared code spliced by
//! [`shader::compose`]). Atoms reach the GPU three ways ([`atoms::AtomStructure`]), and σ and the
//! repulsion force find neighbours through an exact grid or the chapter's raster method
//! ([`system::NeighbourSearch`]). [`sim::GpuSimulation`] drives a whole scene with it, and
//! [`bench`] times every pass with timestamp queries.

pub mod atoms;
pub mod bench;
pub mod context;
pub mod error;
pub mod gpu_data;
pub mod passes;
pub mod render;
pub mod shader;
pub mod sim;
pub mod system;
pub mod timing;
pub mod util;

pub use atoms::AtomStructure;
pub use context::GpuContext;
pub use error::GpuError;
pub use system::{GpuOptions, GpuSurface, NeighbourSearch, Pass};
