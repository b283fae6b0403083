//! metasurf-core: the CPU model of "Point-Based Visualization of Metaballs on a GPU"
//! (van Kooten, van den Bergen, Telea; GPU Gems 3, ch. 7).
//!
//! How it works: fluid atoms ([`atoms`], made by a [`source`]: SPH, animated metaballs or particle
//! files read by [`formats`]) define the density field F of [`field`] (Eq. 1), looked up through
//! one of the [`atoms`] structures (the chapter's spatial hash among them). Surface particles
//! ([`surface`], one module per step) are held on F = iso by the velocity constraint of Eq. 2,
//! spread by SPH repulsion (Eq. 5–8) and global dispersion (Eq. 9–12). [`quality`] measures how
//! well they sample the surface. [`scene`] loads the TOML scenes and [`sim`] steps one.
//! Everything is f64 and written for clarity: it is the oracle for the GPU, whose modules carry
//! the same names.
//!
//! ```
//! use metasurf_core::scene::Scene;
//! use metasurf_core::sim::Simulation;
//!
//! let mut scene = Scene::load("lava").unwrap();
//! scene.surface = scene.surface.with_count(512); // fewer particles, same area covered
//! let mut sim = Simulation::new(scene).unwrap();
//! for _ in 0..20 {
//!     sim.step().unwrap();
//! }
//! let m = sim.metrics();
//! assert_eq!(m.count, 512);
//! assert!(m.adherence_rms < 0.01); // in units of h_a
//! ```

pub mod atoms;
pub mod field;
pub mod formats;
pub mod grid;
pub mod kernels;
pub mod quality;
pub mod rng;
pub mod scene;
pub mod sim;
pub mod source;
pub mod surface;

pub use glam::DVec3;
