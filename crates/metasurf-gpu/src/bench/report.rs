//! The benchmark reports as Markdown tables (what `metasurf bench` prints).

use super::render::RenderRow;
use super::BenchReport;

/// The count mode of a row, with the fate pass's cadence where it is not every step.
fn count_label(row: &super::BenchRow) -> String {
    if row.fate_every > 1 {
        format!("{}, fate every {} steps", row.count_mode, row.fate_every)
    } else {
        row.count_mode.clone()
    }
}

/// The report as Markdown tables (what `metasurf bench` prints).
pub fn markdown(r: &BenchReport) -> String {
    let mut s = format!(
        "adapter: {} ({}, driver {}); copy bandwidth {:.1} GB/s (read + write){}\n\n",
        r.adapter,
        r.backend,
        r.driver.trim(),
        r.copy_gb_per_s,
        if r.timestamps { "" } else { "; NO TIMESTAMP QUERIES: pass times unavailable" }
    );
    s.push_str("| N | M | atoms | search | count | step median ms | fate share | step p95 ms | CPU hash build ms | upload MB | lost % |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    for row in &r.rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {:.3} | {:.1} % | {:.3} | {} | {:.1} | {} |\n",
            row.particles,
            row.atoms,
            row.structure,
            row.search,
            count_label(row),
            row.step_median_ms,
            100.0 * row.fate_fraction,
            row.step_p95_ms,
            row.cpu_build_ms.map_or("–".into(), |v| format!("{v:.1}")),
            row.upload_bytes as f64 * 1e-6,
            row.lost_fraction.map_or("–".into(), |v| format!("{:.2}", 100.0 * v)),
        ));
    }
    s.push_str("\nPer pass (median / p95 ms, minimum bytes per particle, GB/s, fraction of copy bandwidth):\n\n| N | M | atoms | search | count | pass | median ms | p95 ms | B/particle | GB/s | of copy |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    for row in &r.rows {
        for p in &row.passes {
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {:.4} | {:.4} | {:.0} | {:.1} | {:.1} % |\n",
                row.particles,
                row.atoms,
                row.structure,
                row.search,
                count_label(row),
                p.pass,
                p.median_ms,
                p.p95_ms,
                p.bytes_per_particle,
                p.gb_per_s,
                100.0 * p.fraction_of_copy
            ));
        }
    }
    s.push_str("\nRaster search: particles lost per step by viewport size:\n\n| N | M | viewport | lost % |\n|---|---|---|---|\n");
    for l in &r.raster_loss {
        s.push_str(&format!(
            "| {} | {} | {}² | {:.2} |\n",
            l.particles,
            l.atoms,
            l.viewport,
            100.0 * l.lost_fraction
        ));
    }
    s
}

/// Render rows as a Markdown table, then per N the comparison the chapter claims: points (tiled
/// splats plus the surface step) against the cheapest marching-cubes resolution whose FLIP is at
/// least as good.
pub fn render_markdown(adapter: &str, rows: &[RenderRow]) -> String {
    let mut s = format!("adapter: {adapter}\n\n| method | size | N | M | GPU ms median | p95 | FLIP vs ray traced | triangles | passes (median ms) |\n|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let passes: Vec<String> = r.passes.iter().map(|(n, m, _)| format!("{n} {m:.3}")).collect();
        s.push_str(&format!(
            "| {} | {}x{} | {} | {} | {:.3} | {:.3} | {:.4} | {} | {} |\n",
            r.method,
            r.width,
            r.height,
            r.particles,
            r.atoms,
            r.total_median_ms,
            r.total_p95_ms,
            r.flip_mean,
            r.triangles.map_or("-".into(), |t| t.to_string()),
            passes.join(", ")
        ));
    }
    if rows.iter().all(|r| r.total_median_ms == 0.0) {
        s.push_str("\nThis adapter has no timestamp queries: no GPU times.\n");
        return s;
    }
    let mut ns: Vec<u32> = rows.iter().map(|r| r.particles).collect();
    ns.dedup();
    for n in ns {
        let of_n: Vec<&RenderRow> = rows.iter().filter(|r| r.particles == n).collect();
        let Some(p) = of_n.iter().find(|r| r.method == "points (tiled)") else { continue };
        let step = p.step_median_ms.unwrap_or(0.0);
        let points = p.total_median_ms + step;
        s.push_str(&format!(
            "\nN = {n}: points (tiled) {:.3} ms render + {:.3} ms surface step = {:.3} ms, FLIP {:.4}. ",
            p.total_median_ms, step, points, p.flip_mean
        ));
        let mut mcs: Vec<&&RenderRow> = of_n.iter().filter(|r| r.triangles.is_some()).collect();
        mcs.sort_by(|a, b| a.total_median_ms.total_cmp(&b.total_median_ms));
        match mcs.iter().find(|r| r.flip_mean <= p.flip_mean) {
            Some(mc) => s.push_str(&format!(
                "The cheapest marching cubes at equal or lower FLIP: {} at {:.3} ms (FLIP {:.4}), {:.1}× the points' time.\n",
                mc.method,
                mc.total_median_ms,
                mc.flip_mean,
                mc.total_median_ms / points.max(1e-9)
            )),
            None => s.push_str("No marching-cubes resolution measured reaches the points' FLIP.\n"),
        }
    }
    s
}
