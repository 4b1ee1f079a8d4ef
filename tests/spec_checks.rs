//! The check values of SPEC §1, from the thesis, at 1e-4.

use dexplore::commands::measures;
use dexplore::robot::{planar3, rediestro};

fn close(what: &str, got: f64, want: f64, tol: f64) {
    assert!((got - want).abs() <= tol, "{what}: got {got}, SPEC says {want}");
}

#[test]
fn planar3_tip_point_and_mass_matrix_at_the_rrodm_start() {
    let r = planar3();
    let q: Vec<f64> = [-35.0f64, 135.0, -135.0].iter().map(|d| d.to_radians()).collect();
    let m = measures(&r, &q, None).unwrap();
    close("x", m.position[0], 1.4647, 1e-4);
    close("y", m.position[1], -0.1623, 1e-4);
    let want = [[37.5736, 11.7157, 12.9289], [11.7157, 15.8579, 2.9289], [12.9289, 2.9289, 10.0]];
    for i in 0..3 {
        for j in 0..3 {
            close(&format!("M{}{}", i + 1, j + 1), m.mass_matrix[i][j], want[i][j], 1e-4);
        }
    }
    close("cond M", m.cond_m, 10.380, 1e-3);
    // Planar arm in a horizontal plane: no gravity torques.
    assert!(m.gravity.iter().all(|g| *g == 0.0));
}

#[test]
fn planar3_mass_matrix_matches_the_corrected_closed_form_4_56() {
    // (4.56) with the erratum of SPEC §1 (M13 = a3 + b c23 + d c3), at many configurations.
    let r = planar3();
    let (m1, m2, m3, l) = (10.0, 10.0, 10.0, 1.0);
    let a1 = (m1 + m2 + m3) * l * l + (m2 + m3) * l * l + m3 * l * l;
    let a2 = (m2 + m3) * l * l + m3 * l * l;
    let a3 = m3 * l * l;
    let (a, b, d) = ((m2 + m3) * l * l, m3 * l * l, m3 * l * l);
    let mut rng = dexplore::util::SplitMix64::new(11);
    for _ in 0..100 {
        let q: Vec<f64> = (0..3).map(|_| rng.range(-3.1, 3.1)).collect();
        let (c2, c3, c23) = (q[1].cos(), q[2].cos(), (q[1] + q[2]).cos());
        let want = [
            [
                a1 + 2.0 * a * c2 + 2.0 * b * c23 + 2.0 * d * c3,
                a2 + a * c2 + b * c23 + 2.0 * d * c3,
                a3 + b * c23 + d * c3,
            ],
            [0.0, a2 + 2.0 * d * c3, a3 + d * c3],
            [0.0, 0.0, a3],
        ];
        let m = dexplore::dynamics::mass_matrix(&r, &q);
        for i in 0..3 {
            for j in i..3 {
                close(&format!("M{}{}", i + 1, j + 1), m[(i, j)], want[i][j], 1e-10);
            }
        }
    }
}

#[test]
fn rediestro_at_home() {
    let r = rediestro();
    let q = r.home.clone().unwrap();
    let m = measures(&r, &q, None).unwrap();
    for (k, v) in [0.0618, 0.2314, 0.1747].iter().enumerate() {
        close("home point", m.position[k], *v, 1e-4);
    }
    let rot = [[0.14420, -0.24879, -0.95776], [-0.92960, 0.29771, -0.21729], [0.33919, 0.92167, -0.18835]];
    for i in 0..3 {
        for j in 0..3 {
            close(&format!("R{}{}", i + 1, j + 1), m.rotation[i][j], rot[i][j], 1e-4);
        }
    }
    let s = (7.0f64 / 3.0).sqrt();
    assert_eq!(m.singular_values.len(), 6);
    for sv in &m.singular_values {
        close("singular value of J_N", *sv, s, 1e-3);
    }
    close("cond J_N", m.m2, 1.0002, 1e-4);
    let diag = [7.8809, 7.2335, 8.0286, 8.4303, 2.0987, 0.6526, 0.0181];
    for (i, d) in diag.iter().enumerate() {
        close(&format!("M{}{}", i + 1, i + 1), m.mass_matrix[i][i], *d, 1e-4);
    }
    close("trace M", (0..7).map(|i| m.mass_matrix[i][i]).sum(), 34.3425, 1e-4);
    close("cond M", m.cond_m, 873.15, 1e-2);
    let g = [0.0, -45.8724, 65.4405, 37.3222, 0.9018, 8.0901, 0.5387];
    for (i, v) in g.iter().enumerate() {
        close(&format!("g{}", i + 1), m.gravity[i], *v, 1e-4);
    }
}

#[test]
fn rediestro_link_inertias_are_physical_under_pauls_reading() {
    // SPEC §1: only with moments and products about the frame origin (tensor −∫xy dm) is every
    // link's centre-of-mass inertia positive definite and within the triangle inequality.
    let r = rediestro();
    for (i, j) in r.joints.iter().enumerate() {
        let mut ev: Vec<f64> = j.inertial.inertia.symmetric_eigen().eigenvalues.iter().copied().collect();
        ev.sort_by(f64::total_cmp);
        assert!(ev[0] > 0.0, "link {}: principal moments {ev:?} not positive", i + 1);
        assert!(ev[0] + ev[1] >= ev[2], "link {}: principal moments {ev:?} violate the triangle inequality", i + 1);
        assert!(j.inertial.check().is_ok());
    }
}
