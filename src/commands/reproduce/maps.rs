//! Workspace dexterity maps of both robots.

use super::{Context, Section};
use crate::commands::{MapConfig, MapSummary, write_map};
use crate::error::Result;
use crate::robot::{planar3, rediestro};
use std::fmt::Write as _;

/// Both robots' maps.
struct Maps {
    backend: String,
    planar3: MapSummary,
    rediestro: MapSummary,
}

pub(super) fn run(ctx: &Context) -> Result<Box<dyn Section>> {
    let ev = ctx.evaluator()?;
    let p3 = planar3();
    let cfg = MapConfig::default();
    let d = ctx.dir.file("maps/planar3/x")?.parent().expect("dir").to_path_buf();
    let sp = write_map(&p3, ev, &cfg, &d)?;
    let r7 = rediestro();
    let d = ctx.dir.file("maps/rediestro/x")?.parent().expect("dir").to_path_buf();
    let sr = write_map(&r7, ev, &MapConfig { polish: true, ..cfg.clone() }, &d)?;
    if !matches!(&sr.details, crate::commands::MapDetails::Voxel { polish: Some(_), .. }) {
        return Err(crate::Error::invalid("reproduce", "the REDIESTRO map is not a polished voxel map"));
    }
    Ok(Box::new(Maps { backend: ev.describe(), planar3: sp, rediestro: sr }))
}

impl Section for Maps {
    fn render(&self) -> String {
        let (sp, sr) = (&self.planar3, &self.rediestro);
        let mut s = String::new();
        writeln!(
            s,
            "Backend: {}. Files: `maps/planar3/` and `maps/rediestro/` (`map.csv`, `summary.json`, PNGs; \
         `map.vtk` for ParaView).\n",
            self.backend
        )
        .ok();
        writeln!(
            s,
            "**planar3**: best value over the self-motion (φ sampled every 0.5°, both elbows, closed-form IK) on a \
         0.01 m grid: {} cells from {} configurations in {:.1} s. The thesis's isotropic optimum (M3 = 1, \
         cond J = 1) is reachable wherever the best cond(J) is 1 in the map:\n",
            sp.cells, sp.configurations, sp.seconds
        )
        .ok();
        // The radii at which the best cond(J) is (numerically) 1.
        let c = crate::commands::ISOTROPIC_COND_J;
        match &sp.details {
            crate::commands::MapDetails::Planar { isotropic_radii_m: Some([rmin, rmax]), .. } => writeln!(
                s,
                "- best cond(J) ≤ {c} (M3 ≥ {:.4}) for {rmin:.2} m ≤ r ≤ {rmax:.2} m from the base.\n",
                2.0 * c / (1.0 + c * c)
            ),
            _ => writeln!(s, "- no cell has a best cond(J) ≤ {c}.\n"),
        }
        .ok();
        s += "| best M3 over the self-motion | cond(J) over (q2, q3) | best cond(M) over the self-motion |\n|---|---|---|\n";
        s += "| ![](maps/planar3/map_m3.png) | ![](maps/planar3/joint_map_cond_j.png) | ![](maps/planar3/map_cond_m.png) |\n\n";
        let crate::commands::MapDetails::Voxel {
            max_distance_m: max_distance, home_voxel, polish: Some(polish), ..
        } = &sr.details
        else {
            return s + "The REDIESTRO map is not a polished voxel map.\n";
        };
        let report = &polish.report;
        let before = polish.home_voxel_before.as_ref().and_then(|h| h.voxel);
        let after = home_voxel.as_ref().and_then(|h| h.voxel);
        writeln!(
        s,
        "**rediestro**: {} configurations (Halton over [−π, π]⁷) binned into {} reachable 5 cm voxels, sampled and polished in {:.1} s; \
         largest reach sampled {:.4} m (Table 5.1: 1.488 m). The voxel of the home point holds {} samples; \
         its best sample has cond(J) = {:.3} (M3 = {:.4}). `--polish` (SQP ascent of M3 over the configurations \
         whose point stays in the voxel, from every voxel's best sample, then {} passes spreading each improved \
         optimum to the neighbours it beats, {} SQP solves in all) improved best M3 in {} of {} voxels (median \
         gain {:.1}%; {} voxels' final best came from a neighbour's start; {} first-pass solves did not converge) \
         and brought the home voxel to cond(J) = {:.4} (M3 = {:.5}); no voxel got worse, by construction and as \
         `tests/maps.rs` checks (which also samples around polished optima and finds nothing better).\n",
        sr.configurations,
        sr.cells,
        sr.seconds,
        max_distance,
        before.map_or(0, |v| v.count),
        before.map_or(f64::NAN, |v| v.best_cond_j),
        before.map_or(f64::NAN, |v| v.best_m3),
        report.passes.saturating_sub(1),
        report.solves,
        report.improved,
        report.voxels,
        100.0 * report.median_gain,
        report.from_neighbour,
        report.failed,
        after.map_or(f64::NAN, |v| v.best_cond_j),
        after.map_or(f64::NAN, |v| v.best_m3),
    )
    .ok();
        s += "| best M3, x–z plane through the base | best cond(J), layer of the home point | best cond(M), x–z plane |\n|---|---|---|\n";
        s += "| ![](maps/rediestro/slice_base_m3.png) | ![](maps/rediestro/slice_z_cond_j.png) | ![](maps/rediestro/slice_base_cond_m.png) |\n";
        s
    }
}
