//! Hole filling (not in the chapter): moves the densest on-surface particles onto surface points
//! that no particle covers, so parts that split off without particles get some.

use super::{StepConstants, SurfaceParticles, FILL_MAX_FRACTION};
use glam::DVec3;

impl SurfaceParticles {
    /// Hole filling: moves the densest on-surface particles onto `uncovered` surface points (each
    /// already on F = iso), skipping points within the splat radius of one already filled, at
    /// most [`FILL_MAX_FRACTION`] of the particles. Returns how many moved.
    pub fn fill_holes(&mut self, uncovered: &[DVec3], k: &StepConstants) -> usize {
        let max = ((self.len() as f64 * FILL_MAX_FRACTION) as usize).max(1);
        let r2 = k.splat_radius.powi(2);
        let mut placed: Vec<DVec3> = Vec::new();
        // Spread the choice over the list (reference points come in mesh order, i.e. clustered).
        let stride = (uncovered.len() / max).max(1);
        for start in 0..stride {
            for x in uncovered.iter().skip(start).step_by(stride) {
                if placed.len() >= max {
                    break;
                }
                if placed.iter().all(|p| (*p - *x).length_squared() >= r2) {
                    placed.push(*x);
                }
            }
        }
        let mut donors: Vec<usize> = (0..self.len()).filter(|&i| self.on_surface(i, k)).collect();
        donors.sort_by(|&a, &b| self.sigma[b].total_cmp(&self.sigma[a]));
        let moves = placed.len().min(donors.len());
        for (x, &i) in placed.iter().zip(&donors).take(moves) {
            self.pos[i] = *x;
            self.d_rep[i] = DVec3::ZERO;
            self.vel[i] = DVec3::ZERO;
        }
        moves
    }
}
