//! Core checks: the robot models and measures at the reference configurations against the
//! thesis and SPEC.

use super::{Context, Section, check_row};
use crate::commands::{MeasuresReport, measures};
use crate::error::Result;
use crate::report::write_json;
use crate::robot::{planar3, rediestro};
use std::fmt::Write as _;

/// The measures of both robots at their reference configurations.
struct Checks {
    planar3: MeasuresReport,
    rediestro: MeasuresReport,
}

pub(super) fn run(ctx: &Context) -> Result<Box<dyn Section>> {
    let dir = &ctx.dir;
    let p3 = planar3();
    let planar3 = measures(&p3, &p3.home.clone().expect("home"), None)?;
    write_json(&dir.file("core/measures_planar3.json")?, &planar3)?;
    let r7 = rediestro();
    let rediestro = measures(&r7, &r7.home.clone().expect("home"), None)?;
    write_json(&dir.file("core/measures_rediestro.json")?, &rediestro)?;
    Ok(Box::new(Checks { planar3, rediestro }))
}

impl Section for Checks {
    fn render(&self) -> String {
        let (m, r) = (&self.planar3, &self.rediestro);
        let mut s = String::new();
        s += "Files: `core/measures_planar3.json`, `core/measures_rediestro.json` (the JSON of `dexplore measures`).\n\n";
        s += "| quantity | thesis / SPEC | dexplore | difference |\n|---|---|---|---|\n";
        check_row(&mut s, "planar3 tip x at (−35°, 135°, −135°) (§4.3)", 1.4647, m.position[0]);
        check_row(&mut s, "planar3 tip y", -0.1623, m.position[1]);
        for (i, j, v) in
            [(0, 0, 37.5736), (0, 1, 11.7157), (0, 2, 12.9289), (1, 1, 15.8579), (1, 2, 2.9289), (2, 2, 10.0)]
        {
            check_row(&mut s, &format!("planar3 M{}{}", i + 1, j + 1), v, m.mass_matrix[i][j]);
        }
        check_row(&mut s, "planar3 cond(M)", 10.380, m.cond_m);
        for (k, v) in [0.0618, 0.2314, 0.1747].iter().enumerate() {
            check_row(&mut s, &format!("rediestro home point {} (5.6)", ["x", "y", "z"][k]), *v, r.position[k]);
        }
        let sq = (7.0f64 / 3.0).sqrt();
        check_row(&mut s, "rediestro σ_max(J_N) at home (√(7/3))", sq, r.singular_values[0]);
        check_row(&mut s, "rediestro σ_min(J_N) at home (√(7/3))", sq, r.singular_values[5]);
        check_row(&mut s, "rediestro cond(J_N) at home (Fig 5.2: 1)", 1.0002, r.m2);
        let diag = [7.8809, 7.2335, 8.0286, 8.4303, 2.0987, 0.6526, 0.0181];
        for (i, d) in diag.iter().enumerate() {
            check_row(&mut s, &format!("rediestro M{}{} at home", i + 1, i + 1), *d, r.mass_matrix[i][i]);
        }
        check_row(&mut s, "rediestro cond(M) at home", 873.15, r.cond_m);
        let g = [0.0, -45.8724, 65.4405, 37.3222, 0.9018, 8.0901, 0.5387];
        for (i, v) in g.iter().enumerate() {
            check_row(&mut s, &format!("rediestro g{} at home (N·m)", i + 1), *v, r.gravity[i]);
        }
        s += "\nThe orientation of frame 7 at home, rows (SPEC: (0.14420, −0.24879, −0.95776), \
              (−0.92960, 0.29771, −0.21729), (0.33919, 0.92167, −0.18835)):\n\n";
        for row in &r.rotation {
            writeln!(s, "    ({:.5}, {:.5}, {:.5})", row[0], row[1], row[2]).ok();
        }
        s += "\nErratum (SPEC §1): (4.56) prints M13 = a3 + b·c23 + 2d·c3; the model (and the value above) \
              gives a3 + b·c23 + d·c3. All dynamics are computed from the model by RNEA/CRBA.\n";
        s
    }
}
