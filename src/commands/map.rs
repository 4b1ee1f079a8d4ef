//! `dexplore map`: workspace dexterity maps as CSV, PNG, VTK and JSON.

use crate::batch::Evaluator;
use crate::error::Result;
use crate::explore::map::{
    MapMeasure, PlanarMapOptions, VoxelMap, VoxelMapOptions, planar_map, planar3r_lengths, voxel_map,
};
use crate::report::plot::{Grid2, heatmap};
use crate::report::{CsvWriter, Output, StagedDir, fmt_number, write_json, write_text};
use crate::robot::Robot;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// What `dexplore map` was asked for.
#[derive(Clone, Debug)]
pub struct MapConfig {
    /// The measure shown first (all are computed).
    pub measure: MapMeasure,
    /// Planar grid spacing (m); `None`: 0.01.
    pub cell: Option<f64>,
    /// Samples of φ for planar maps.
    pub phi_samples: usize,
    /// Voxel-map samples.
    pub samples: u64,
    /// Quasi-random sequence seed.
    pub seed: u64,
    /// Voxel maps: refine each voxel's best sample by SQP with the position held.
    pub polish: bool,
}

impl Default for MapConfig {
    fn default() -> Self {
        Self { measure: MapMeasure::M3, cell: None, phi_samples: 720, samples: 1_000_000, seed: 1, polish: false }
    }
}

/// Summary of a map run (also written as `summary.json`).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct MapSummary {
    /// `planar` or `voxel`.
    pub kind: String,
    /// Robot name.
    pub robot: String,
    /// Configurations evaluated.
    pub configurations: u64,
    /// Cells (or voxels) with a value.
    pub cells: usize,
    /// Seconds of the whole map.
    pub seconds: f64,
    /// The batch backend.
    pub backend: String,
    /// Further figures of the map's kind.
    pub details: MapDetails,
}

/// The figures of a planar or a voxel map (written flat into summary.json).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
#[serde(untagged)]
pub enum MapDetails {
    /// A planar 3R map.
    Planar {
        /// Grid cell (m).
        cell_m: f64,
        /// Orientations sampled per elbow branch.
        phi_samples: usize,
        /// The arm's link lengths (m).
        link_lengths: [f64; 3],
        /// The (q₂, q₃) map's cell (rad).
        joint_cell_rad: f64,
        /// The best value of each measure over the workspace.
        best_over_workspace: std::collections::BTreeMap<String, f64>,
        /// The least and largest distance from the base of the cells whose best cond(J) is at
        /// most [`ISOTROPIC_COND_J`]: where the thesis's isotropic optimum is reachable (none
        /// where no cell is).
        isotropic_radii_m: Option<[f64; 2]>,
    },
    /// A voxel map.
    Voxel {
        /// Voxel edge (m).
        voxel_m: f64,
        /// Seed of the Halton sampling.
        seed: u64,
        /// Largest distance of a sampled operation point from the base (m).
        max_distance_m: f64,
        /// The voxel of the home point.
        home_voxel: Option<HomeVoxel>,
        /// The polish (`--polish`): its report and the home voxel before it.
        polish: Option<Polish>,
    },
}

/// The cond(J) up to which a planar map's cell counts as isotropic ([`MapDetails::Planar`]); for
/// a 2 × n Jacobian M3 = 2c/(1 + c²) at c = cond(J), 0.9988 here.
pub const ISOTROPIC_COND_J: f64 = 1.05;

/// The voxel that holds the robot's home operation point.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct HomeVoxel {
    /// Its integer index.
    pub index: [i32; 3],
    /// Its samples' figures, if any sample fell into it.
    pub voxel: Option<VoxelBest>,
}

/// A voxel's sample count and best values.
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct VoxelBest {
    /// Samples in the voxel.
    pub count: u64,
    /// Best M3.
    pub best_m3: f64,
    /// Best cond(J).
    pub best_cond_j: f64,
}

/// What `--polish` did.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Polish {
    /// The polish's report.
    pub report: crate::explore::map::PolishReport,
    /// The home voxel as sampled, before the polish.
    pub home_voxel_before: Option<HomeVoxel>,
}

impl MapConfig {
    /// The cell size that applies to this robot: the planar grid (0.01 m) or voxel (0.05 m) default.
    pub fn cell_for(&self, robot: &Robot) -> f64 {
        self.cell.unwrap_or(if planar3r_lengths(robot).is_ok() { 0.01 } else { 0.05 })
    }

    /// Checks the request before any work (cell size, memory, samples).
    pub fn check(&self, robot: &Robot) -> Result<()> {
        if self.samples == 0 || self.phi_samples == 0 {
            return Err(crate::Error::invalid("--samples/--phi-samples", "must be at least 1"));
        }
        if self.samples > MAX_MAP_SAMPLES {
            return Err(crate::Error::invalid(
                "--samples",
                format!("{}: at most {MAX_MAP_SAMPLES:.0e} configurations per map", self.samples as f64),
            ));
        }
        if self.phi_samples > MAX_PHI_SAMPLES {
            return Err(crate::Error::invalid(
                "--phi-samples",
                format!("{}: at most {MAX_PHI_SAMPLES} orientations per elbow branch", self.phi_samples),
            ));
        }
        if self.polish && planar3r_lengths(robot).is_ok() {
            return Err(crate::Error::invalid(
                "--polish",
                "refines voxel maps; a planar 3R map is already the best over the self-motion (to the φ sampling)",
            ));
        }
        crate::explore::map::check_request(robot, self.cell_for(robot))
    }
}

/// The most configurations of a voxel map (`--samples`): hours on one CPU thread, minutes on a
/// GPU; memory does not grow with it (the samples stream in chunks).
pub const MAX_MAP_SAMPLES: u64 = 10_000_000_000;
/// The most orientations per elbow branch of a planar map (`--phi-samples`).
pub const MAX_PHI_SAMPLES: usize = 100_000;

/// Computes a map (planar for planar 3R arms, voxels otherwise) and writes it into `dir`.
pub fn write_map(robot: &Robot, ev: &dyn Evaluator, cfg: &MapConfig, dir: &Path) -> Result<MapSummary> {
    cfg.check(robot)?;
    let start = Instant::now();
    let mut order: Vec<MapMeasure> = vec![cfg.measure];
    order.extend(MapMeasure::ALL.into_iter().filter(|m| *m != cfg.measure));
    let summary = if planar3r_lengths(robot).is_ok() {
        let opts =
            PlanarMapOptions { cell: cfg.cell.unwrap_or(0.01), phi_samples: cfg.phi_samples, ..Default::default() };
        let map = planar_map(robot, ev, &opts)?;
        let ws = &map.workspace;
        let mut csv = CsvWriter::create(
            &dir.join("map.csv"),
            &std::iter::once("x".to_string())
                .chain(std::iter::once("y".to_string()))
                .chain(MapMeasure::ALL.iter().map(|m| format!("best_{}", m.name())))
                .collect::<Vec<_>>(),
        )?;
        let mut cells = 0;
        let mut isotropic: Option<[f64; 2]> = None;
        let cond_j = ws.of(MapMeasure::CondJ);
        for j in 0..ws.ny {
            for i in 0..ws.nx {
                let k = j * ws.nx + i;
                if ws.values[2][k].is_nan() {
                    continue;
                }
                cells += 1;
                let (x, y) = (ws.x0 + i as f64 * ws.dx, ws.y0 + j as f64 * ws.dy);
                if cond_j[k] <= ISOTROPIC_COND_J {
                    let r = x.hypot(y);
                    isotropic = Some(isotropic.map_or([r, r], |[a, b]| [a.min(r), b.max(r)]));
                }
                let mut row = vec![x, y];
                row.extend(ws.values.iter().map(|v| v[k]));
                csv.row(&row)?;
            }
        }
        csv.flush()?;
        let jm = &map.joint;
        let mut csv = CsvWriter::create(
            &dir.join("joint_map.csv"),
            &["q2".to_string(), "q3".to_string()]
                .into_iter()
                .chain(MapMeasure::ALL.iter().map(|m| m.name().to_string()))
                .collect::<Vec<_>>(),
        )?;
        for j in 0..jm.ny {
            for i in 0..jm.nx {
                let k = j * jm.nx + i;
                let mut row = vec![jm.x0 + i as f64 * jm.dx, jm.y0 + j as f64 * jm.dy];
                row.extend(jm.values.iter().map(|v| v[k]));
                csv.row(&row)?;
            }
        }
        csv.flush()?;
        for m in &order {
            heatmap(
                &dir.join(format!("map_{}.png", m.name())),
                &format!("{}: best {} over the self-motion", robot.name, m.name()),
                "x (m)",
                "y (m)",
                &plot_grid(ws, *m),
                m.label(),
                m.log_scale(),
            )?;
            heatmap(
                &dir.join(format!("joint_map_{}.png", m.name())),
                &format!("{}: {} over (q2, q3), any q1", robot.name, m.name()),
                "q2 (rad)",
                "q3 (rad)",
                &plot_grid(jm, *m),
                m.label(),
                m.log_scale(),
            )?;
        }
        let best = |m: MapMeasure| {
            ws.of(m).iter().copied().filter(|v| !v.is_nan()).fold(f64::NAN, |a, b| if m.better(b, a) { b } else { a })
        };
        MapSummary {
            kind: "planar".into(),
            robot: robot.name.clone(),
            configurations: map.configurations,
            cells,
            seconds: start.elapsed().as_secs_f64(),
            backend: ev.describe(),
            details: MapDetails::Planar {
                cell_m: opts.cell,
                phi_samples: opts.phi_samples,
                link_lengths: map.lengths,
                joint_cell_rad: jm.dx,
                best_over_workspace: MapMeasure::ALL.iter().map(|m| (m.name().to_string(), best(*m))).collect(),
                isotropic_radii_m: isotropic,
            },
        }
    } else {
        let opts = VoxelMapOptions { voxel: cfg.cell.unwrap_or(0.05), samples: cfg.samples, seed: cfg.seed };
        let mut map = voxel_map(robot, ev, &opts)?;
        let sampled_home = home_voxel(robot, &map);
        let polished = if cfg.polish { Some(crate::explore::map::polish(robot, &mut map)?) } else { None };
        write_voxel_outputs(robot, &map, &order, dir)?;
        let home_voxel = home_voxel(robot, &map);
        MapSummary {
            kind: "voxel".into(),
            robot: robot.name.clone(),
            configurations: map.samples,
            cells: map.voxels.len(),
            seconds: start.elapsed().as_secs_f64(),
            backend: ev.describe(),
            details: MapDetails::Voxel {
                voxel_m: map.voxel,
                seed: opts.seed,
                max_distance_m: map.max_distance,
                home_voxel,
                polish: polished.map(|report| Polish { report, home_voxel_before: sampled_home }),
            },
        }
    };
    write_json(&dir.join("summary.json"), &summary)?;
    Ok(summary)
}

/// The voxel holding the robot's home operation point: index, count, best M3 and cond(J).
fn home_voxel(robot: &Robot, map: &VoxelMap) -> Option<HomeVoxel> {
    robot.home.as_ref().map(|h| {
        let p = crate::kinematics::forward(robot, h).tool.pos;
        let index = map.index_of([p.x, p.y, p.z]);
        let voxel =
            map.voxels.get(&index).map(|v| VoxelBest { count: v.count, best_m3: v.best[2], best_cond_j: v.best[1] });
        HomeVoxel { index, voxel }
    })
}

/// map.csv, the VTK grid and the PNG slices of a voxel map.
fn write_voxel_outputs(robot: &Robot, map: &VoxelMap, order: &[MapMeasure], dir: &Path) -> Result<()> {
    let n = robot.dof();
    let mut header: Vec<String> = ["x", "y", "z", "count"].iter().map(|s| s.to_string()).collect();
    header.extend(MapMeasure::ALL.iter().map(|m| format!("best_{}", m.name())));
    header.extend((1..=n).map(|i| format!("q_best_m3_{i}")));
    let mut csv = CsvWriter::create(&dir.join("map.csv"), &header)?;
    let mut keys: Vec<&[i32; 3]> = map.voxels.keys().collect();
    keys.sort();
    for k in &keys {
        let v = &map.voxels[*k];
        let c = map.center(**k);
        let mut fields: Vec<String> = c.iter().map(|x| fmt_number(*x)).collect();
        fields.push(v.count.to_string());
        fields.extend(v.best.iter().map(|x| fmt_number(*x)));
        fields.extend(v.best_m3_q.iter().map(|x| fmt_number(*x)));
        csv.text_row(&fields)?;
    }
    csv.flush()?;

    // Legacy VTK structured points over the bounding box of the reachable voxels.
    let (lo, hi) = map.bounds();
    let dims = [0, 1, 2].map(|d| (hi[d] - lo[d] + 1) as usize);
    let mut vtk = String::new();
    writeln!(
        vtk,
        "# vtk DataFile Version 3.0\ndexplore voxel map of {} (voxel {} m)\nASCII\nDATASET STRUCTURED_POINTS",
        robot.name, map.voxel
    )
    .ok();
    writeln!(vtk, "DIMENSIONS {} {} {}", dims[0], dims[1], dims[2]).ok();
    let o = map.center(lo);
    writeln!(
        vtk,
        "ORIGIN {} {} {}\nSPACING {h} {h} {h}\nPOINT_DATA {}",
        o[0],
        o[1],
        o[2],
        dims.iter().product::<usize>(),
        h = map.voxel
    )
    .ok();
    let each = |f: &dyn Fn(Option<&crate::explore::map::Voxel>) -> String, vtk: &mut String| {
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    let idx = [lo[0] + i as i32, lo[1] + j as i32, lo[2] + k as i32];
                    vtk.push_str(&f(map.voxels.get(&idx)));
                    vtk.push('\n');
                }
            }
        }
    };
    vtk.push_str("SCALARS count int 1\nLOOKUP_TABLE default\n");
    each(&|v| v.map_or("0".into(), |v| v.count.to_string()), &mut vtk);
    for (mi, m) in MapMeasure::ALL.iter().enumerate() {
        writeln!(vtk, "SCALARS best_{} double 1\nLOOKUP_TABLE default", m.name()).ok();
        each(
            &|v| {
                v.map_or(
                    "nan".into(),
                    |v| if v.best[mi].is_finite() { format!("{}", v.best[mi]) } else { "nan".into() },
                )
            },
            &mut vtk,
        );
    }
    write_text(&dir.join("map.vtk"), &vtk)?;

    // Slices: the vertical x–z plane through the base (y = 0) and the horizontal layer at the
    // home point (or through the base).
    let base = robot.base.pos;
    let z_at = robot.home.as_ref().map_or(base.z, |h| crate::kinematics::forward(robot, h).tool.pos.z);
    let jy = map.index_of([0.0, base.y, 0.0])[1];
    let kz = map.index_of([0.0, 0.0, z_at])[2];
    let h = map.voxel;
    let slice = |f: &dyn Fn([i32; 3]) -> f64, horizontal: bool| -> Grid2 {
        let (a, b) = if horizontal { (0, 1) } else { (0, 2) };
        let (na, nb) = (dims[a], dims[b]);
        let mut values = vec![f64::NAN; na * nb];
        for jb in 0..nb {
            for ia in 0..na {
                let mut idx = if horizontal { [0, 0, kz] } else { [0, jy, 0] };
                idx[a] = lo[a] + ia as i32;
                idx[b] = lo[b] + jb as i32;
                values[jb * na + ia] = f(idx);
            }
        }
        Grid2 { x0: (lo[a] as f64 + 0.5) * h, dx: h, nx: na, y0: (lo[b] as f64 + 0.5) * h, dy: h, ny: nb, values }
    };
    let plane = [
        (false, format!("x–z plane, y ∈ [{:.2}, {:.2}) m", jy as f64 * h, (jy + 1) as f64 * h), "z (m)", "base"),
        (true, format!("layer z ∈ [{:.2}, {:.2}) m", kz as f64 * h, (kz + 1) as f64 * h), "y (m)", "z"),
    ];
    for (horizontal, where_, ylabel, tag) in &plane {
        let count = slice(&|idx| map.voxels.get(&idx).map_or(f64::NAN, |v| v.count as f64), *horizontal);
        heatmap(
            &dir.join(format!("slice_{tag}_count.png")),
            &format!("{}: samples per voxel, {where_}", robot.name),
            "x (m)",
            ylabel,
            &count,
            "samples",
            true,
        )?;
        for m in order
            .iter()
            .filter(|m| matches!(m, MapMeasure::M3 | MapMeasure::CondJ | MapMeasure::CondM | MapMeasure::Dci))
        {
            let mi = MapMeasure::ALL.iter().position(|x| x == m).expect("measure");
            let g = slice(&|idx| map.voxels.get(&idx).map_or(f64::NAN, |v| v.best[mi]), *horizontal);
            heatmap(
                &dir.join(format!("slice_{tag}_{}.png", m.name())),
                &format!("{}: best {}, {where_}", robot.name, m.name()),
                "x (m)",
                ylabel,
                &g,
                m.label(),
                m.log_scale(),
            )?;
        }
    }
    Ok(())
}

/// `dexplore map`: computes and writes a map into `out`, atomically.
pub fn map(robot: &Robot, ev: &dyn Evaluator, cfg: &MapConfig, out: &Output) -> Result<MapSummary> {
    let dir = StagedDir::new(out, "map")?;
    let s = write_map(robot, ev, cfg, dir.path())?;
    dir.commit()?;
    Ok(s)
}

/// The heat-map grid of one measure of a map.
fn plot_grid(map: &crate::explore::map::Map2, m: MapMeasure) -> crate::report::plot::Grid2 {
    crate::report::plot::Grid2 {
        x0: map.x0,
        dx: map.dx,
        nx: map.nx,
        y0: map.y0,
        dy: map.dy,
        ny: map.ny,
        values: map.of(m).to_vec(),
    }
}
