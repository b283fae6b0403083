//! The viewer's camera: an orbit about a target point, with pan and zoom.
//!
//! How it works: the eye sits at `distance` from `target` in the direction given by `yaw` (about
//! +y) and `pitch` (above the horizon), with +y up as [`Camera`] has it. Dragging turns yaw and
//! pitch by a fixed angle per pixel; panning moves the target in the view plane by the world
//! size of a pixel at the target's depth, so the point under the cursor follows it; zooming
//! scales the distance. The pitch stays short of the poles, where the view's up would flip.

use glam::DVec3;
use metasurf_gpu::render::Camera;

/// Radians per pixel of drag.
pub const TURN_PER_PIXEL: f64 = 0.008;
/// The distance's factor per zoom step (one wheel notch in; negative steps zoom out).
pub const ZOOM_PER_STEP: f64 = 0.9;
/// The farthest the pitch goes from the horizon (radians): short of the poles.
pub const MAX_PITCH: f64 = 1.55;

/// An orbiting camera (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Orbit {
    pub target: DVec3,
    pub distance: f64,
    /// Radians about +y; 0 looks along −z (the eye on +z).
    pub yaw: f64,
    /// Radians above the horizon.
    pub pitch: f64,
    pub fov_y_deg: f64,
}

impl Orbit {
    /// The orbit whose camera is `c` (its eye direction, pitch clamped short of the poles).
    pub fn from_camera(c: &Camera) -> Self {
        let d = c.eye - c.target;
        let distance = d.length().max(1e-9);
        let pitch = (d.y / distance).clamp(-1.0, 1.0).asin().clamp(-MAX_PITCH, MAX_PITCH);
        let yaw = if d.x == 0.0 && d.z == 0.0 { 0.0 } else { d.x.atan2(d.z) };
        Self { target: c.target, distance, yaw, pitch, fov_y_deg: c.fov_y_deg }
    }

    /// The unit vector from the target to the eye.
    pub fn back(&self) -> DVec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        DVec3::new(cp * sy, sp, cp * cy)
    }

    pub fn camera(&self) -> Camera {
        Camera {
            eye: self.target + self.distance * self.back(),
            target: self.target,
            fov_y_deg: self.fov_y_deg,
        }
    }

    /// Turns the eye about the target by a drag of (dx, dy) pixels: right moves the eye left
    /// around the target (the scene turns with the cursor), down raises it.
    pub fn rotate(&mut self, dx: f64, dy: f64) {
        self.yaw -= dx * TURN_PER_PIXEL;
        self.pitch = (self.pitch + dy * TURN_PER_PIXEL).clamp(-MAX_PITCH, MAX_PITCH);
    }

    /// Moves the target (and the eye with it) in the view plane by a drag of (dx, dy) pixels
    /// in a view `height` pixels tall, so that the point under the cursor at the target's depth
    /// follows the cursor.
    pub fn pan(&mut self, dx: f64, dy: f64, height: f64) {
        let back = self.back();
        let right = DVec3::Y.cross(back).normalize_or_zero();
        let up = back.cross(right);
        let per_pixel =
            2.0 * self.distance * (0.5 * self.fov_y_deg.to_radians()).tan() / height.max(1.0);
        self.target += (-dx * right + dy * up) * per_pixel;
    }

    /// Zooms by `steps` wheel notches (positive: nearer), the distance kept within 10⁻⁶..10⁶
    /// times the starting one's scale.
    pub fn zoom(&mut self, steps: f64) {
        self.distance = (self.distance * ZOOM_PER_STEP.powf(steps)).clamp(1e-6, 1e6);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: DVec3, b: DVec3) -> bool {
        (a - b).length() < 1e-12 * (1.0 + a.length())
    }

    #[test]
    fn an_orbit_gives_back_the_camera_it_came_from() {
        let c = Camera {
            eye: DVec3::new(1.0, 2.0, 3.0),
            target: DVec3::new(0.5, 0.1, -0.2),
            fov_y_deg: 35.0,
        };
        let o = Orbit::from_camera(&c);
        let back = o.camera();
        assert!(close(back.eye, c.eye), "{:?} vs {:?}", back.eye, c.eye);
        assert_eq!(back.target, c.target);
    }

    #[test]
    fn rotating_keeps_the_distance_and_a_full_turn_comes_back() {
        let c = Camera { eye: DVec3::new(0.0, 0.0, 2.0), target: DVec3::ZERO, fov_y_deg: 35.0 };
        let mut o = Orbit::from_camera(&c);
        let steps = 100;
        let px = std::f64::consts::TAU / TURN_PER_PIXEL / steps as f64;
        for _ in 0..steps {
            o.rotate(px, 0.0);
            assert!(((o.camera().eye - o.target).length() - 2.0).abs() < 1e-12);
        }
        assert!(close(o.camera().eye, c.eye), "{:?}", o.camera().eye);
        // A quarter turn right puts the eye on −x: the scene turned with the cursor.
        o.rotate(0.25 * steps as f64 * px, 0.0);
        assert!(close(o.camera().eye, DVec3::new(-2.0, 0.0, 0.0)), "{:?}", o.camera().eye);
    }

    #[test]
    fn the_pitch_stops_short_of_the_pole() {
        let mut o =
            Orbit::from_camera(&Camera { eye: DVec3::Z, target: DVec3::ZERO, fov_y_deg: 35.0 });
        o.rotate(0.0, 1e6);
        assert_eq!(o.pitch, MAX_PITCH);
        o.rotate(0.0, -1e6);
        assert_eq!(o.pitch, -MAX_PITCH);
    }

    #[test]
    fn panning_moves_the_point_under_the_cursor_with_it() {
        // Eye on +z looking at the origin: a drag of the view's full height moves the target by
        // the view's height at the target's depth, 2 d tan(fov/2), right drag → target left.
        let mut o = Orbit::from_camera(&Camera {
            eye: DVec3::new(0.0, 0.0, 4.0),
            target: DVec3::ZERO,
            fov_y_deg: 90.0,
        });
        o.pan(100.0, 0.0, 100.0);
        assert!(close(o.target, DVec3::new(-8.0, 0.0, 0.0)), "{:?}", o.target);
        o.pan(0.0, 50.0, 100.0);
        assert!(close(o.target, DVec3::new(-8.0, 4.0, 0.0)), "{:?}", o.target);
        assert!((o.distance - 4.0).abs() < 1e-12);
    }

    #[test]
    fn zooming_in_and_out_returns() {
        let mut o = Orbit::from_camera(&Camera {
            eye: DVec3::new(0.0, 1.0, 3.0),
            target: DVec3::ZERO,
            fov_y_deg: 35.0,
        });
        let d = o.distance;
        o.zoom(3.0);
        assert!((o.distance - d * 0.9f64.powi(3)).abs() < 1e-12);
        o.zoom(-3.0);
        assert!((o.distance - d).abs() < 1e-12);
    }
}
