//! Statistics of timed runs: median and 95th percentile, and the minimum bytes each pass moves
//! per particle.

pub fn median_p95(mut v: Vec<f64>) -> (f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0);
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    (at(0.5), at(0.95))
}

/// Minimum bytes per particle of each pass (see the module docs); `cap_ratio` = grid cells per
/// particle, `atoms_per_particle` = M / N.
pub fn bytes_per_particle(pass: &str, cap_ratio: f64, atoms_per_particle: f64) -> f64 {
    // Grid build per point: bounds 16, count 16 + 8, scatter 8 + 4 + 4, rank 8 + 4 + 4, gather
    // 4 + 16 + 16; the scan reads and writes every cell in use once per level (≈ 8 B a cell;
    // the particle grid's cell grows until the grid fits its cap, so it uses half to all of
    // the cap: the cap is taken).
    let grid = 16.0 + 24.0 + 16.0 + 16.0 + 36.0;
    match pass {
        "particles.grid" => grid + 8.0 * cap_ratio,
        "particles.bounds" => 16.0,
        "atoms.grid" => (grid + 32.0 + 8.0 * 2.0) * atoms_per_particle,
        "repulsion" => 16.0 + 16.0,
        "raster.points" => 16.0,
        "raster.splats" => 16.0,
        "raster.gather" => 16.0 + 16.0,
        "constrain" => 16.0 * 3.0 + 16.0 * 3.0 + 4.0,
        "disperse" => 4.0 + 4.0 + 4.0 + 16.0,
        "integrate" => 16.0 * 3.0 + 16.0,
        _ => 0.0,
    }
}
