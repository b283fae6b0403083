//! The pinhole camera of every render method: view-projection matrices, and the per-pixel view
//! rays as one affine map of the pixel position (computed in f64).

use glam::{DMat4, DVec3, Mat4};
use serde::Serialize;

/// A pinhole camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Camera {
    pub eye: DVec3,
    pub target: DVec3,
    pub fov_y_deg: f64,
}

impl Camera {
    /// Looks at the centre of a box from above and in front, far enough to see all of it.
    pub fn framing(lo: DVec3, hi: DVec3) -> Self {
        let centre = 0.5 * (lo + hi);
        let radius = 0.5 * (hi - lo).length().max(1e-3);
        let fov_y_deg: f64 = 35.0;
        let dist = 1.15 * radius / (0.5 * fov_y_deg.to_radians()).sin();
        let dir = DVec3::new(0.45, 0.55, 1.0).normalize();
        Self { eye: centre + dir * dist, target: centre, fov_y_deg }
    }

    /// The unnormalised view ray through the centre of pixel (0, 0) of a `width`×`height` image,
    /// and its change per pixel in x and y (the ray is affine in the pixel position).
    pub fn rays(&self, width: u32, height: u32) -> [DVec3; 3] {
        let inv = self.view_proj(width as f64 / height as f64).inverse();
        let ray = |x: f64, y: f64| {
            let ndc = (2.0 * (x + 0.5) / width as f64 - 1.0, 1.0 - 2.0 * (y + 0.5) / height as f64);
            let a = inv * glam::DVec4::new(ndc.0, ndc.1, 0.0, 1.0);
            let b = inv * glam::DVec4::new(ndc.0, ndc.1, 1.0, 1.0);
            b.truncate() / b.w - a.truncate() / a.w
        };
        let r00 = ray(0.0, 0.0);
        [r00, ray(1.0, 0.0) - r00, ray(0.0, 1.0) - r00]
    }

    pub(crate) fn view_proj(&self, aspect: f64) -> DMat4 {
        let near = 0.01 * (self.eye - self.target).length();
        let far = 100.0 * (self.eye - self.target).length();
        let view = DMat4::look_at_rh(self.eye, self.target, DVec3::Y);
        DMat4::perspective_rh(self.fov_y_deg.to_radians(), aspect, near, far) * view
    }

    pub(crate) fn matrices(&self, aspect: f64) -> (Mat4, Mat4, f64) {
        let vp = self.view_proj(aspect);
        (vp.as_mat4(), vp.inverse().as_mat4(), (0.5 * self.fov_y_deg.to_radians()).tan())
    }
}
