use super::test_support::{gauss, round, scan, square};
use super::*;
use crate::registration::rng::SplitMix64;
use crate::Iso3;
use nalgebra::{Point3, UnitQuaternion, Vector3};

fn confined(column: &ColumnModel, xyz: &[[f64; 3]], offset_m: f64) -> (Shells, Confinement) {
    let shells = offset_shells(column, offset_m);
    let c = confine(column, &shells, xyz);
    (shells, c)
}

#[test]
fn shells_offset_every_face_and_confinement_sorts_points() {
    let c = square("A", 2.0, 3.0, 0.5);
    let s = offset_shells(&c, 0.005);
    let close = |a: Solid, b: [f64; 4]| match a {
        Solid::Box {
            half_x_m,
            half_y_m,
            z_min_m,
            z_max_m,
        } => [half_x_m, half_y_m, z_min_m, z_max_m]
            .iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() < 1e-12),
        Solid::Cylinder { .. } => false,
    };
    assert!(close(s.external, [0.305, 0.205, -0.005, 3.605]), "{s:?}");
    assert!(close(s.internal, [0.295, 0.195, 0.005, 3.595]), "{s:?}");
    let at = |x: f64, y: f64, z: f64| {
        let p = c.site_from_column(&Point3::new(x, y, z));
        [p.x, p.y, p.z]
    };
    // On the +x face, just inside, far outside (a scaffold pole 0.7 m out), and on the top of a partial lift.
    let pts = [
        at(0.302, 0.1, 1.0),
        at(0.1, 0.0, 1.2),
        at(1.0, 0.0, 1.0),
        at(0.0, 0.1, 3.603),
    ];
    let k = confine(&c, &s, &pts);
    assert_eq!((k.p0.len(), k.p1.len(), k.pn), (2, 1, 1));
    assert!((k.p0[0][0] - 0.302).abs() < 1e-12, "{k:?}");
    let r = round("R", 0.0, 0.0);
    let s = offset_shells(&r, 0.01);
    assert!(s.external.contains([0.259, 0.0, 1.0]) && !s.internal.contains([0.259, 0.0, 1.0]));
    assert!(!s.external.contains([0.0, 0.261, 1.0]));
    assert!((r.volume_m3(2.0) - std::f64::consts::PI * 0.0625 * 2.0).abs() < 1e-12);
}

/// On a dense, clean shell the seed's rule finds the top to its 10 mm step.
#[test]
fn the_seed_rule_finds_a_dense_clean_top() {
    let c = square("A", 0.0, 0.0, 0.2);
    let mut rng = SplitMix64::new(1);
    let xyz = scan(&c, 2.4, 0.01, 0.001, 0.0005, &mut rng);
    let (_, k) = confined(&c, &xyz, 0.005);
    let h = height_seed(&k.p0, c.design_height_m, &HeightConfig::default()).expect("points");
    assert!((h - 2.4).abs() <= 0.011, "{h}");
}

/// A laser scan's rows are centimetres apart and noisy: the seed's rule stops at the first sparse slice,
/// far below the top, while the robust variant holds 2 mm per metre.
#[test]
fn on_sparse_noisy_shells_the_seed_rule_fails_and_the_robust_one_holds() {
    let cfg = HeightConfig::default();
    for (k, c) in [square("A", 0.0, 0.0, 0.3), round("R", 5.0, 1.0)]
        .iter()
        .enumerate()
    {
        let mut rng = SplitMix64::new(7 + k as u64);
        let truth = 2.47;
        let xyz = scan(c, truth, 0.05, 0.06, 0.010, &mut rng);
        let (shells, conf) = confined(c, &xyz, 0.03);
        let seed = height_seed(&conf.p0, c.design_height_m, &cfg).expect("points");
        assert!(
            seed < truth - 0.3,
            "the seed's rule stopped at {seed} on {}",
            c.id
        );
        let robust = height_robust(&conf, &shells, c.design_height_m, &cfg);
        assert_eq!(robust.method, HeightMethod::TopFace);
        assert!(
            (robust.height_m - truth).abs() <= 0.002 * truth,
            "{robust:?} on {}",
            c.id
        );
    }
}

/// Without a top face (a scanner below the top) the windowed shell rule stays within its window; formwork
/// hiding the newest lift's sides does not hide the top face.
#[test]
fn the_shell_rule_without_a_top_and_the_top_face_behind_formwork() {
    let cfg = HeightConfig::default();
    let c = square("A", 0.0, 0.0, 0.0);
    let mut rng = SplitMix64::new(3);
    let truth = 3.0;
    let full = scan(&c, truth, 0.03, 0.03, 0.005, &mut rng);
    let sides: Vec<[f64; 3]> = full
        .iter()
        .copied()
        .filter(|p| !(p[0].abs() < 0.28 && p[1].abs() < 0.18 && p[2] > 10.5))
        .collect();
    let (shells, conf) = confined(&c, &sides, 0.02);
    let h = height_robust(&conf, &shells, c.design_height_m, &cfg);
    assert_eq!(h.method, HeightMethod::Shell);
    // Within a row of the top (rows 3 cm apart).
    assert!((h.height_m - truth).abs() <= 0.031, "{h:?}");
    // The last 1.2 m behind formwork 6 cm out: its sides are outside the shell, the top face is seen.
    let mut hidden: Vec<[f64; 3]> = full
        .iter()
        .copied()
        .filter(|p| p[2] < 10.0 + truth - 1.2 || p[2] > 10.0 + truth - 0.01)
        .collect();
    for z in 0..40 {
        hidden.push([0.36, 0.0, 10.0 + truth - 1.2 + z as f64 * 0.03]);
    }
    let (shells, conf) = confined(&c, &hidden, 0.02);
    let h = height_robust(&conf, &shells, c.design_height_m, &cfg);
    assert_eq!(h.method, HeightMethod::TopFace);
    assert!((h.height_m - truth).abs() <= 0.002 * truth, "{h:?}");
    let seed = height_seed(&conf.p0, c.design_height_m, &cfg).expect("points");
    assert!(seed < truth - 1.1, "{seed}");
    // The same with the top face unseen (boards 5 cm above it shadow it from a grazing mast): the shell
    // shows only the lift below, 1.2 m low (the third-party bag's K2 at epoch 8 read 2.34 m of 3.60 m), so
    // nothing is measured.
    let no_top: Vec<[f64; 3]> = hidden
        .iter()
        .copied()
        .filter(|p| p[2] < 10.0 + truth - 0.05)
        .collect();
    let (shells, conf) = confined(&c, &no_top, 0.02);
    let h = height_robust(&conf, &shells, c.design_height_m, &cfg);
    assert_eq!(h.method, HeightMethod::Unseen, "{h:?}");
    // Bare ground in the footprint: not started.
    let (shells, conf) = confined(&c, &scan(&c, 0.0, 0.03, 0.03, 0.005, &mut rng), 0.02);
    assert_eq!(
        height_robust(&conf, &shells, c.design_height_m, &cfg).height_m,
        0.0
    );
}

/// A cloud moved by a few centimetres and a few tenths of a degree is brought back onto the model; a cloud
/// already on it is left alone.
#[test]
fn alignment_recovers_a_displaced_column_area_and_skips_an_aligned_one() {
    let columns = [
        square("A", -6.0, -4.0, 0.0),
        round("B", 0.0, -4.0),
        square("C", 6.0, -4.0, 0.6),
        square("D", -6.0, 4.0, 0.0),
        round("E", 0.0, 4.0),
        square("F", 6.0, 4.0, -0.2),
    ];
    let heights = [3.6, 2.4, 1.2, 3.6, 2.0, 0.8];
    let mut rng = SplitMix64::new(11);
    let truth: Vec<[f64; 3]> = columns
        .iter()
        .zip(heights)
        .flat_map(|(c, h)| scan(c, h, 0.04, 0.05, 0.01, &mut rng))
        .collect();
    let cfg = AlignmentConfig::default();
    let aligned = align_column_area(&columns, &heights, &truth, &cfg);
    assert!(!aligned.applied, "{aligned:?}");
    assert!(aligned.residual_m < 0.012, "{aligned:?}");
    let error = Iso3::from_parts(
        Vector3::new(0.06, -0.09, 0.04).into(),
        UnitQuaternion::from_euler_angles(0.002, -0.003, 0.006),
    );
    let moved: Vec<[f64; 3]> = truth
        .iter()
        .map(|p| {
            let q = error * Point3::from(*p);
            [q.x, q.y, q.z]
        })
        .collect();
    let a = align_column_area(&columns, &heights, &moved, &cfg);
    assert!(a.applied, "{a:?}");
    assert!(
        a.residual_m < 0.012 && a.initial_residual_m > a.residual_m,
        "{a:?}"
    );
    let back = a.aligned_from_site * error;
    for c in &columns {
        for z in [0.0, 3.6] {
            let p = Point3::new(c.base_site_m[0], c.base_site_m[1], c.base_site_m[2] + z);
            let miss = (back * p - p).norm();
            assert!(miss < 0.003, "{} at {z} m: {miss} m", c.id);
        }
    }
}

/// A worker standing where a column will rise shows a flat top 1.75 m up but no body of the column under it
/// (no shell, no formwork): not started. A column nothing of which is seen is unseen, not zero.
#[test]
fn a_worker_in_the_footprint_is_no_column_and_nothing_seen_is_unseen() {
    let cfg = HeightConfig::default();
    let c = round("R", 0.0, 0.0);
    let mut rng = SplitMix64::new(5);
    let mut xyz = scan(&c, 0.0, 0.03, 0.03, 0.005, &mut rng);
    for k in 0..40 {
        let a = f64::from(k) * std::f64::consts::TAU / 40.0;
        for z in 0..35 {
            xyz.push([0.2 * a.cos(), 0.2 * a.sin(), 10.0 + f64::from(z) * 0.05]);
        }
        xyz.push([0.1 * a.cos(), 0.1 * a.sin(), 11.75]);
    }
    let (shells, conf) = confined(&c, &xyz, 0.03);
    let h = height_robust(&conf, &shells, c.design_height_m, &cfg);
    assert_eq!((h.height_m, h.method), (0.0, HeightMethod::None), "{h:?}");
    // Only the ground just outside the faces (P0's bottom band) and far points: nothing of the column.
    let [hx, _] = c.section.half_extents_m();
    let far = [
        [50.0, 50.0, 10.0],
        [hx + 0.01, 0.0, 10.0],
        [0.0, -hx - 0.02, 10.005],
    ];
    let (shells, conf) = confined(&c, &far, 0.03);
    assert_eq!(
        height_robust(&conf, &shells, c.design_height_m, &cfg).method,
        HeightMethod::Unseen
    );
}

/// A column hidden behind taller ones, a few stray points of its top and sides seen, is unseen — not "not
/// started" (it read 0 before: CC2 of the columns scenario, days 5–6).
#[test]
fn a_column_glimpsed_too_little_to_measure_is_unseen_not_zero() {
    let cfg = HeightConfig::default();
    let c = square("Q", 0.0, 0.0, 0.3);
    let mut rng = SplitMix64::new(8);
    let full = scan(&c, 1.2, 0.03, 0.05, 0.005, &mut rng);
    let glimpse: Vec<[f64; 3]> = full
        .iter()
        .filter(|p| p[2] > 10.2)
        .step_by(97)
        .take(5)
        .copied()
        .collect();
    assert!(glimpse.len() == 5, "{}", glimpse.len());
    let (shells, conf) = confined(&c, &glimpse, 0.03);
    let h = height_robust(&conf, &shells, c.design_height_m, &cfg);
    assert_eq!(h.method, HeightMethod::Unseen, "{h:?}");
    // The whole scan measures it.
    let (shells, conf) = confined(&c, &full, 0.03);
    let h = height_robust(&conf, &shells, c.design_height_m, &cfg);
    assert!((h.height_m - 1.2).abs() < 0.003, "{h:?}");
}

/// A mast's registration off by 0.2 mrad of roll (3 mm across the area) is corrected at every column, with
/// formwork boards 6 cm outside the faces turned to the mast and the tops of two columns known. (The
/// simulator's scan that made the former alignment slide is in analytics' `tests_sim`.)
#[test]
fn alignment_corrects_a_registration_tilt_despite_formwork() {
    let columns: Vec<ColumnModel> = (0..12)
        .map(|k| {
            let (x, y) = (-9.0 + 6.0 * (k % 4) as f64, -6.0 + 6.0 * (k / 4) as f64);
            match k % 2 {
                0 => square(&format!("S{k}"), x, y, 0.0),
                _ => round(&format!("R{k}"), x, y),
            }
        })
        .collect();
    let heights = [1.2, 3.6, 2.4, 1.2, 3.6, 2.4, 1.2, 3.6, 2.4, 1.2, 3.6, 2.4];
    let mut rng = SplitMix64::new(23);
    let mut truth = Vec::new();
    for (c, h) in columns.iter().zip(heights) {
        // Seen from +y, as a mast there sees it: the faces turned away are hidden.
        let [cx, cy, _] = c.base_site_m;
        truth.extend(
            scan(c, h, 0.04, 0.05, 0.01, &mut rng)
                .into_iter()
                .filter(|p| {
                    let ground = (p[0] - cx).hypot(p[1] - cy) > 0.7;
                    let top = p[2] > h - 0.03;
                    // The board hides the last lift's face behind it.
                    let hidden = p[1] - cy > 0.0 && p[2] > h - 1.2;
                    ground || top || (p[1] - cy > -0.05 && !hidden)
                }),
        );
        // A board on the +y face: 6 cm out, over the last lift, 1.5 cm apart.
        let [hx, hy] = c.section.half_extents_m();
        for i in 0..((2.0 * hx / 0.015) as usize) {
            for j in 0..((1.2 / 0.015) as usize) {
                let (u, z) = (-hx + 0.015 * i as f64, h - 1.2 + 0.015 * j as f64);
                let [x, y, _] = c.base_site_m;
                truth.push([x + u, y + hy + 0.06 + 0.01 * gauss(&mut rng), z]);
            }
        }
    }
    // Roll about a mast 8 m up at (0, 16): z error −0.2 mrad × x.
    let mast = Vector3::new(0.0, 16.0, 8.0);
    let tilt = Iso3::translation(mast.x, mast.y, mast.z)
        * Iso3::from_parts(
            Vector3::zeros().into(),
            UnitQuaternion::from_euler_angles(0.0, 0.0002, 0.0),
        )
        * Iso3::translation(-mast.x, -mast.y, -mast.z);
    let tilted: Vec<[f64; 3]> = truth
        .iter()
        .map(|p| {
            let q = tilt * Point3::from(*p);
            [q.x, q.y, q.z]
        })
        .collect();
    // The tops one mast measures: two columns'; the others bound no faces.
    let tops: Vec<f64> = (0..12)
        .map(|k| if k == 2 || k == 6 { heights[k] } else { 0.0 })
        .collect();
    let a = align_column_area(&columns, &tops, &tilted, &AlignmentConfig::default());
    assert!(a.applied, "{a:?}");
    let back = a.aligned_from_site * tilt;
    for c in &columns {
        let p = Point3::from(c.base_site_m);
        let miss = back * p - p;
        assert!(miss.z.abs() < 0.0005, "{}: {} mm high", c.id, miss.z * 1e3);
        assert!(
            miss.xy().norm() < 0.002,
            "{}: {} mm aside",
            c.id,
            miss.xy().norm() * 1e3
        );
    }
}
