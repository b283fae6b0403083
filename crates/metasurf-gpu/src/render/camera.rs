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

    /// Looks at the box `lo`–`hi` from the same direction as [`Self::framing`], as near as lets
    /// its eight corners fit within 90 % of a `width`×`height` image: a wide flat fluid (a dam
    /// break after the collapse) fills the width instead of a small middle of the frame.
    pub fn fitting(lo: DVec3, hi: DVec3, width: u32, height: u32) -> Self {
        let centre = 0.5 * (lo + hi);
        let fov_y_deg: f64 = 35.0;
        let ty = 0.9 * (0.5 * fov_y_deg.to_radians()).tan();
        let tx = ty * width.max(1) as f64 / height.max(1) as f64;
        let back = DVec3::new(0.45, 0.55, 1.0).normalize();
        let right = DVec3::Y.cross(back).normalize();
        let up = back.cross(right);
        // Corner c at depth z = dist − (c − centre)·back needs |x| ≤ tx z and |y| ≤ ty z.
        let mut dist: f64 = 1e-3;
        for k in 0..8 {
            let c = DVec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            ) - centre;
            let along = c.dot(back);
            dist = dist.max(along + c.dot(right).abs() / tx).max(along + c.dot(up).abs() / ty);
        }
        if !dist.is_finite() {
            return Self::framing(lo, hi);
        }
        Self { eye: centre + back * dist, target: centre, fov_y_deg }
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

    /// Where `p` lands in normalised device coordinates (x, y in [−1, 1] on screen) of an image
    /// of `aspect` = width / height; None behind the camera.
    pub fn project(&self, p: DVec3, aspect: f64) -> Option<(f64, f64)> {
        let c = self.view_proj(aspect) * p.extend(1.0);
        (c.w > 0.0).then(|| (c.x / c.w, c.y / c.w))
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
