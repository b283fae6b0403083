//! The readers under test and what counts as behaving, shared by the seeded mutation test
//! (`tests/hostile.rs`) and the coverage-guided fuzz targets (`fuzz/fuzz_targets/`, which include
//! this file by path): an accepted frame holds only finite positions within ±`MAX_COORDINATE`, an
//! accepted scene the values `Scene::validate` promises, and a refusal names the file.
#![allow(dead_code)]

use metasurf_core::formats::bgeo::parse_bgeo;
use metasurf_core::formats::vtk::parse_vtk;
use metasurf_core::formats::vtu::parse_vtu;
use metasurf_core::formats::{FormatError, ParticleFrame, MAX_COORDINATE};
use metasurf_core::scene::{Scene, SceneError};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reader {
    Bgeo,
    Vtk,
    Vtu,
    Scene,
}

impl Reader {
    pub const ALL: [Reader; 4] = [Reader::Bgeo, Reader::Vtk, Reader::Vtu, Reader::Scene];

    pub fn name(self) -> &'static str {
        match self {
            Reader::Bgeo => "bgeo",
            Reader::Vtk => "vtk",
            Reader::Vtu => "vtu",
            Reader::Scene => "scene",
        }
    }

    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|r| r.name() == s)
    }

    /// The parser's result on `bytes` called `name`: whether it accepted them (and if not, why),
    /// and any broken promise.
    pub fn parse(self, bytes: &[u8], name: &str) -> (Result<(), String>, Option<Problem>) {
        match self {
            Reader::Bgeo => frame_outcome(parse_bgeo(bytes, name), name),
            Reader::Vtk => frame_outcome(parse_vtk(bytes, name), name),
            Reader::Vtu => frame_outcome(parse_vtu(bytes, name), name),
            Reader::Scene => {
                scene_outcome(Scene::parse(&String::from_utf8_lossy(bytes), name), name)
            }
        }
    }
}

/// A broken promise: its class (what kind, for grouping) and the details of this instance.
#[derive(Debug, Clone)]
pub struct Problem {
    pub class: String,
    pub detail: String,
}

impl Problem {
    pub fn new(class: impl Into<String>, detail: impl Into<String>) -> Self {
        Self { class: class.into(), detail: detail.into() }
    }
}

pub fn frame_outcome(
    r: Result<ParticleFrame, FormatError>,
    name: &str,
) -> (Result<(), String>, Option<Problem>) {
    match r {
        Ok(frame) => {
            let bad = (frame.positions.iter())
                .position(|p| !(p.is_finite() && p.abs().max_element() <= MAX_COORDINATE))
                .map(|i| {
                    Problem::new(
                        "Ok with a position that is not finite or beyond MAX_COORDINATE",
                        format!("point {i} of {} is {}", frame.positions.len(), frame.positions[i]),
                    )
                });
            (Ok(()), bad)
        }
        Err(e) => {
            let message = e.to_string();
            let bad = (!message.starts_with(&format!("{name}:"))).then(|| {
                Problem::new("error does not start with the file name", format!("{message:?}"))
            });
            (Err(message), bad)
        }
    }
}

pub fn scene_outcome(
    r: Result<Scene, SceneError>,
    origin: &str,
) -> (Result<(), String>, Option<Problem>) {
    match r {
        Ok(s) => {
            // What `Scene::validate` promises of an accepted scene.
            let positive = [
                ("dt", s.dt),
                ("field.h_a", s.field.h_a),
                ("field.s_a", s.field.s_a),
                ("field.iso", s.field.iso),
                ("surface.spacing", s.surface.spacing),
            ];
            let bad = match positive.iter().find(|(_, v)| !(*v > 0.0 && v.is_finite())) {
                Some((what, v)) => {
                    Some(Problem::new(format!("Ok with {what} not positive"), format!("{v}")))
                }
                None if s.surface.count == 0 => {
                    Some(Problem::new("Ok with surface.count 0", String::new()))
                }
                None => None,
            };
            (Ok(()), bad)
        }
        Err(e) => {
            let message = e.to_string();
            let bad = (!message.contains(&format!("{origin}:")))
                .then(|| Problem::new("error does not name the scene", format!("{message:?}")));
            (Err(message), bad)
        }
    }
}
