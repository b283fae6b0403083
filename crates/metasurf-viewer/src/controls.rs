//! What the user can ask the viewer to do: the [`Action`]s that keys, buttons and scripted
//! tests send, the keys that send them ([`KEYS`], which `?` lists), and the render method
//! choices ([`MethodChoice`]).
//!
//! How it works: the frame loop collects actions from the keys pressed this frame (unless an
//! egui text field has the keyboard) and from the panel's buttons, then applies them in order
//! after the UI has run; parameter edits go the same way ([`Action::Params`]), so a test can
//! script everything a user does.

use metasurf_core::surface::SurfaceParams;
use metasurf_gpu::render::{Method, SplatBackend};

/// One thing the user asked for.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    TogglePlay,
    /// One scene step (pauses).
    Step,
    /// The scene from its start, with the panel's particle count.
    Restart,
    ResetCamera,
    Faster,
    Slower,
    /// The next method for the picture (the left one in a split view).
    NextMethod,
    /// The next method for the split view's right picture.
    NextMethodRight,
    ToggleSplit,
    /// The FLIP error map of the right picture against the left one, in place of the right.
    ToggleFlip,
    TogglePanels,
    /// Each pass's GPU time in the overlay, or only the totals.
    TogglePassTimes,
    ToggleHelp,
    /// Measure the quality metrics of the current particles now.
    Measure,
    Screenshot,
    ToggleRecording,
    Quit,
    /// The surface's parameters as the panel edited them (applied live where they can be).
    Params(SurfaceParams),
    /// A frame sequence's time, seconds.
    Seek(f64),
    /// The particle count the next restart takes.
    Count(usize),
    SetMethod(MethodChoice),
    SetMethodRight(MethodChoice),
    /// Adaptive splat size factor (1..4; 1 = off).
    AdaptiveSize(f64),
    Glass(bool),
    FieldNormals(bool),
}

/// The keys and what they do, in the order `?` lists them.
pub const KEYS: &[(egui::Key, &str, &str)] = &[
    (egui::Key::Space, "Space", "play / pause"),
    (egui::Key::N, "N", "single step"),
    (egui::Key::R, "R", "restart"),
    (egui::Key::C, "C", "reset the camera"),
    (egui::Key::Plus, "+", "play faster"),
    (egui::Key::Equals, "=", "play faster"),
    (egui::Key::Minus, "-", "play slower"),
    (egui::Key::M, "M", "next method (left picture)"),
    (egui::Key::B, "B", "next method (right picture)"),
    (egui::Key::V, "V", "split view on / off"),
    (egui::Key::F, "F", "FLIP error map on the right / the picture"),
    (egui::Key::H, "H", "hide / show the panels"),
    (egui::Key::T, "T", "each pass's GPU time in the overlay / the totals"),
    (egui::Key::Q, "Q", "measure the quality metrics"),
    (egui::Key::P, "P", "screenshot (PNG)"),
    (egui::Key::O, "O", "start / stop recording (MP4 through ffmpeg)"),
    (egui::Key::Questionmark, "?", "this list"),
    (egui::Key::Escape, "Esc", "quit"),
];

/// The mouse, which `?` lists after the keys.
pub const MOUSE: &[(&str, &str)] =
    &[("left drag", "orbit about the target"), ("right or middle drag", "pan"), ("wheel", "zoom")];

/// The action of `key`, if any.
pub fn action_for(key: egui::Key) -> Option<Action> {
    use egui::Key as K;
    Some(match key {
        K::Space => Action::TogglePlay,
        K::N => Action::Step,
        K::R => Action::Restart,
        K::C => Action::ResetCamera,
        K::Plus | K::Equals => Action::Faster,
        K::Minus => Action::Slower,
        K::M => Action::NextMethod,
        K::B => Action::NextMethodRight,
        K::V => Action::ToggleSplit,
        K::F => Action::ToggleFlip,
        K::H => Action::TogglePanels,
        K::T => Action::TogglePassTimes,
        K::Q => Action::Measure,
        K::P => Action::Screenshot,
        K::O => Action::ToggleRecording,
        K::Questionmark => Action::ToggleHelp,
        K::Escape => Action::Quit,
        _ => return None,
    })
}

/// How a picture is drawn: the points by one splat back end, marching cubes at a resolution,
/// or the ray tracer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MethodChoice {
    Points(SplatBackend),
    Mc(u32),
    Raytrace,
}

impl MethodChoice {
    /// The choices in the order M and B cycle through them.
    pub const CYCLE: [MethodChoice; 7] = [
        Self::Points(SplatBackend::Tiled),
        Self::Points(SplatBackend::Atomic),
        Self::Points(SplatBackend::Raster),
        Self::Mc(64),
        Self::Mc(128),
        Self::Mc(256),
        Self::Raytrace,
    ];

    pub fn method(self) -> Method {
        match self {
            Self::Points(_) => Method::Points,
            Self::Mc(r) => Method::Mc(r),
            Self::Raytrace => Method::Raytrace,
        }
    }

    pub fn label(self) -> String {
        match self {
            Self::Points(b) => format!("points ({} splats)", b.name()),
            Self::Mc(r) => format!("marching cubes {r}"),
            Self::Raytrace => "ray tracer".into(),
        }
    }

    /// The choice after this one in [`Self::CYCLE`].
    pub fn next(self) -> Self {
        let k = Self::CYCLE.iter().position(|&c| c == self).map_or(0, |k| k + 1);
        Self::CYCLE[k % Self::CYCLE.len()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_key_does_something_and_the_cycle_comes_round() {
        for (key, name, _) in KEYS {
            assert!(action_for(*key).is_some(), "{name} is listed but does nothing");
        }
        let mut m = MethodChoice::CYCLE[0];
        for _ in 0..MethodChoice::CYCLE.len() {
            m = m.next();
        }
        assert_eq!(m, MethodChoice::CYCLE[0]);
        assert_eq!(MethodChoice::Mc(96).next(), MethodChoice::CYCLE[0]);
    }
}
