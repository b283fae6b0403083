//! Measuring the surface: reference points on the true isosurface ([`isosurface`]), the metrics
//! of a sampling against them ([`metrics`]: adherence, holes, uniformity, off-surface) and
//! marching cubes ([`marching_cubes`], the CPU reference of the GPU's).

pub mod isosurface;
pub mod marching_cubes;
pub mod metrics;
