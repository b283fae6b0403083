//! Where the fluid atoms come from: an SPH fluid ([`sph`], or position-based fluids: [`pbf`]), animated metaballs ([`metaballs`]) or
//! frames of particle files ([`frames`]).
//!
//! How it works: [`AtomSource`] wraps one of them behind `atoms()` and `step(dt)`, so a
//! simulation advances its atoms the same way whatever made them.

pub mod frames;
pub mod metaballs;
pub mod pbf;
pub mod sph;

use crate::atoms::Atoms;
use crate::scene::{Scene, SceneError, Solver};
pub use frames::FrameSequence;
use glam::DVec3;
use metaballs::Metaballs;
use pbf::PbfFluid;
use sph::SphFluid;

/// Where the atoms come from.
#[derive(Debug, Clone)]
pub enum AtomSource {
    Sph(SphFluid),
    Pbf(PbfFluid),
    Metaballs(Metaballs),
    Frames(FrameSequence),
}

impl AtomSource {
    pub fn from_scene(scene: &Scene) -> Result<Self, SceneError> {
        if let Some(spec) = &scene.sph {
            let mut atoms = Atoms::default();
            for f in &spec.fill {
                let a = f.atoms(spec.fluid.spacing);
                atoms.pos.extend(a.pos);
                atoms.vel.extend(a.vel);
            }
            if atoms.is_empty() {
                return Err(SceneError::Invalid {
                    origin: scene.name.clone(),
                    message: "the [[sph.fill]] regions hold no lattice point".into(),
                });
            }
            let (fluid, container) = (spec.fluid.clone(), spec.container.clone());
            Ok(match spec.solver {
                Solver::Muller => Self::Sph(SphFluid::new(fluid, container, atoms)),
                Solver::Pbf => Self::Pbf(PbfFluid::new(fluid, spec.pbf.clone(), container, atoms)),
            })
        } else if let Some(m) = &scene.metaballs {
            Ok(Self::Metaballs(Metaballs::new(m.clone(), scene.seed)))
        } else if let Some(f) = &scene.files {
            // Every frame as it is decoded, not only those that `Scene::from_files` sampled: one
            // point flown off in any frame would ask the metrics for a huge grid, and make the
            // fastest atom (and so the substeps and the step bound) that one point's.
            let (field, cell, units) = (scene.field, 0.25 * scene.field.h_a, f.units);
            let check: frames::FrameCheck = std::sync::Arc::new(move |path, frame| {
                let nodes = crate::quality::isosurface::grid_nodes(frame, field, cell);
                if !(nodes <= crate::quality::isosurface::MAX_GRID_NODES) {
                    let spacing = field.s_a.cbrt();
                    return Err(crate::scene::spread_error(
                        path, &frame.pos, spacing, nodes, units,
                    ));
                }
                Ok(())
            });
            let seq = FrameSequence::read(&f.paths, f.fps, f.units, Some(check))?;
            Ok(Self::Frames(seq))
        } else {
            Err(SceneError::Invalid {
                origin: scene.name.clone(),
                message: "no atom source".into(),
            })
        }
    }

    pub fn atoms(&self) -> &Atoms {
        match self {
            Self::Sph(s) => &s.atoms,
            Self::Pbf(s) => &s.atoms,
            Self::Metaballs(m) => &m.atoms,
            Self::Frames(f) => &f.atoms,
        }
    }

    /// Which set of particles the atoms are ([`FrameSequence::particle_set`]; other sources
    /// keep theirs): where it changes over a step, positions at t and t + dt do not correspond.
    pub fn particle_set(&self) -> u64 {
        match self {
            Self::Frames(f) => f.particle_set(),
            _ => 0,
        }
    }

    /// Whether the atoms move continuously from now on (false where a frame sequence holds a
    /// frame and then jumps to the next: frames of other particles without ids).
    pub fn continuous(&self) -> bool {
        match self {
            Self::Frames(f) => f.interpolated(),
            _ => true,
        }
    }

    /// The current atoms' positions at `t_end`, where a frame sequence moves past the end of
    /// its segment by then ([`FrameSequence::current_set_at`]); None otherwise.
    pub fn current_set_at(&self, t_end: f64) -> Option<Vec<DVec3>> {
        match self {
            Self::Frames(f) => f.current_set_at(t_end),
            _ => None,
        }
    }

    /// Advances by `dt`. Only a frame sequence can fail: a file decoded now that is bad.
    pub fn step(&mut self, dt: f64) -> Result<(), SceneError> {
        match self {
            Self::Sph(s) => s.step(dt),
            Self::Pbf(s) => s.step(dt),
            Self::Metaballs(m) => m.step(dt),
            Self::Frames(f) => return f.set_time(f.time + dt),
        }
        Ok(())
    }
}
