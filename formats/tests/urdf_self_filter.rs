//! A machine unlike either preset, described as a third party would: a URDF written here (a long boxy
//! boom on an offset pivot, a cylindrical arm, a box bucket, a cab on a fixed joint, joint axes along −y,
//! a driver's joint names). Its arm points are generated from hand-computed link poses (planar geometry
//! in the swing plane, not our kinematics) with 2 cm of range noise, over a ground disc; the self-filter
//! built from the URDF must remove ≥ 99.5 % of the arm points and keep ≥ 99 % of the ground, and so must
//! the equivalent DH table with cylinders round the same links.

use nalgebra::Point3;
use sitetwin_core::kinematics::DhLink;
use sitetwin_core::machine::MachineDescription;
use sitetwin_core::selffilter::self_filter;
use sitetwin_core::{Iso3, PointCloud};
use sitetwin_formats::urdf::{parse_urdf, UrdfError};
use std::f64::consts::{FRAC_PI_2, PI};

const NAMES: [&str; 4] = [
    "ex1_swing_joint",
    "ex1_boom_joint",
    "ex1_arm_joint",
    "ex1_bucket_joint",
];
const BOOM_M: f64 = 5.2;
const ARM_M: f64 = 2.7;

fn urdf(extra: &str) -> String {
    format!(
        r#"<?xml version="1.0"?>
<robot name="ex1">
  <link name="base_link">
    <collision><origin xyz="-0.6 0 1.0"/><geometry><box size="3.0 2.4 1.2"/></geometry></collision>
  </link>
  <link name="cab_link">
    <collision><origin xyz="0 0 0.6"/><geometry><box size="1.0 0.9 1.2"/></geometry></collision>
  </link>
  <joint name="cab_mount" type="fixed">
    <parent link="base_link"/><child link="cab_link"/><origin xyz="0.4 0.8 1.6"/>
  </joint>
  <link name="swing_link"/>
  <joint name="ex1_swing_joint" type="continuous">
    <parent link="base_link"/><child link="swing_link"/><origin xyz="0 0 1.4"/><axis xyz="0 0 1"/>
  </joint>
  <link name="boom_link">
    <collision><origin xyz="2.6 0 0"/><geometry><box size="5.2 0.6 0.5"/></geometry></collision>
  </link>
  <joint name="ex1_boom_joint" type="revolute">
    <parent link="swing_link"/><child link="boom_link"/><origin xyz="0.3 0 0.35"/><axis xyz="0 -1 0"/>
    <limit lower="-1.0" upper="1.2" effort="1" velocity="1"/>
  </joint>
  <link name="arm_link">
    <collision><origin xyz="1.35 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.2" length="2.7"/></geometry></collision>
  </link>
  <joint name="ex1_arm_joint" type="revolute">
    <parent link="boom_link"/><child link="arm_link"/><origin xyz="5.2 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-2.9" upper="-0.4" effort="1" velocity="1"/>
  </joint>
  <link name="bucket_link">
    <collision><origin xyz="0.5 0 0"/><geometry><box size="0.6 1.2 0.8"/></geometry></collision>
  </link>
  <joint name="ex1_bucket_joint" type="revolute">
    <parent link="arm_link"/><child link="bucket_link"/><origin xyz="2.7 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-2.6" upper="1.0" effort="1" velocity="1"/>
  </joint>
  <link name="bucket_tip"/>
  <joint name="tip" type="fixed"><parent link="bucket_link"/><child link="bucket_tip"/><origin xyz="0.9 0 0"/></joint>
  {extra}
</robot>"#
    )
}

/// A small deterministic generator (xorshift), so the test needs no RNG crate.
struct Rng(u64);
impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

/// A link in the swing plane: pivot `(r, z)` (z above the swing pivot), direction angle `theta` from
/// horizontal; a point at `u` along it, `v` across it in the plane (up at theta 0), `w` sideways.
fn on_link(psi: f64, pivot: (f64, f64), theta: f64, u: f64, v: f64, w: f64) -> [f64; 3] {
    let r = pivot.0 + u * theta.cos() - v * theta.sin();
    let z = pivot.1 + u * theta.sin() + v * theta.cos();
    [
        r * psi.cos() - w * psi.sin(),
        r * psi.sin() + w * psi.cos(),
        1.4 + z,
    ]
}

/// The boom, arm and bucket pivots `(r, z)` in the swing plane (z above the swing pivot), by hand.
fn pivots(boom: f64, arm: f64) -> [(f64, f64); 3] {
    let p0 = (0.3, 0.35);
    let p1 = (p0.0 + BOOM_M * boom.cos(), p0.1 + BOOM_M * boom.sin());
    let p2 = (
        p1.0 + ARM_M * (boom + arm).cos(),
        p1.1 + ARM_M * (boom + arm).sin(),
    );
    [p0, p1, p2]
}

/// Points on the surfaces of the boom box, the arm cylinder and the bucket box at joint angles `q`, and
/// ground points on a 12 m disc; labels true for the machine's links.
fn labelled_cloud(q: [f64; 4], rng: &mut Rng) -> (Vec<[f64; 3]>, Vec<bool>) {
    let [psi, boom, arm, bucket] = q;
    let [p0, p1, p2] = pivots(boom, arm);
    let mut points = Vec::new();
    let mut labels = Vec::new();
    let noise = |rng: &mut Rng, p: [f64; 3]| p.map(|c| c + rng.range(-0.02, 0.02));
    for _ in 0..6000 {
        // A box face point: one coordinate at its extreme.
        let face = |rng: &mut Rng, half: [f64; 3]| {
            let mut c = half.map(|h| rng.range(-h, h));
            let k = (rng.unit() * 3.0) as usize % 3;
            c[k] = if rng.unit() < 0.5 { -half[k] } else { half[k] };
            c
        };
        let [u, v, w] = face(rng, [BOOM_M / 2.0, 0.25, 0.3]);
        points.push(noise(rng, on_link(psi, p0, boom, u + BOOM_M / 2.0, v, w)));
        let phi = rng.range(0.0, 2.0 * PI);
        let u = rng.range(0.0, ARM_M);
        points.push(noise(
            rng,
            on_link(psi, p1, boom + arm, u, 0.2 * phi.cos(), 0.2 * phi.sin()),
        ));
        let [u, v, w] = face(rng, [0.3, 0.4, 0.6]);
        points.push(noise(
            rng,
            on_link(psi, p2, boom + arm + bucket, u + 0.5, v, w),
        ));
        labels.extend([true; 3]);
    }
    for _ in 0..30000 {
        let (r, a) = (12.0 * rng.unit().sqrt(), rng.range(0.0, 2.0 * PI));
        points.push(noise(rng, [r * a.cos(), r * a.sin(), 0.0]));
        labels.push(false);
    }
    (points, labels)
}

/// Shares of arm points removed and ground points kept by `machine` at `q`, sensor on the cab.
fn figures(machine: &MachineDescription, q: [f64; 4], seed: u64) -> (f64, f64) {
    let mut rng = Rng(seed);
    let (points, labels) = labelled_cloud(q, &mut rng);
    let machine_from_sensor = Iso3::translation(0.4, 0.8, 2.6);
    let sensor_from_machine = machine_from_sensor.inverse();
    let cloud = PointCloud::from_xyz(
        points
            .iter()
            .map(|p| {
                (sensor_from_machine * Point3::from(*p))
                    .coords
                    .map(|c| c as f32)
                    .into()
            })
            .collect(),
    );
    let shapes = machine.filter_shapes(&q).expect("four angles");
    let kept = self_filter(&cloud, &machine_from_sensor, &shapes, 0.15).keep;
    let share = |arm: bool, want_kept: bool| {
        let of: Vec<bool> = labels
            .iter()
            .zip(&kept)
            .filter(|(l, _)| **l == arm)
            .map(|(_, k)| *k)
            .collect();
        of.iter().filter(|k| **k == want_kept).count() as f64 / of.len() as f64
    };
    (share(true, false), share(false, true))
}

/// At every pose of [`POSES`]: ≥ 99.5 % of the arm points removed and ≥ 99 % of the ground kept.
fn holds_the_goals(machine: &MachineDescription, label: &str) {
    for (k, q) in POSES.into_iter().enumerate() {
        let (removed, kept) = figures(machine, q, 7 + k as u64);
        eprintln!("{label} pose {k}: {removed:.4} of arm points removed, {kept:.4} of ground kept");
        assert!(
            removed >= 0.995,
            "{label} pose {k}: {removed:.4} of the arm removed"
        );
        assert!(
            kept >= 0.99,
            "{label} pose {k}: {kept:.4} of the ground kept"
        );
    }
}

/// Poses with the bucket low over the ground (digging, and curled in front of the tracks) and high.
const POSES: [[f64; 4]; 3] = [
    [0.4, -0.25, -1.2, -1.0],
    [-1.9, 0.1, -2.2, -1.6],
    [2.8, 0.9, -0.8, 0.4],
];

#[test]
fn a_third_party_urdf_filters_its_arm_and_keeps_the_ground() {
    let machine = parse_urdf(&urdf(""), &NAMES).expect("the URDF reads");
    assert_eq!(machine.joints.len(), 4);
    assert_eq!(machine.solids.len(), 5, "body, cab, boom, arm, bucket");
    holds_the_goals(&machine, "URDF");
    // The figures come from the pose: the same points with the filter swung 1 rad away keep the arm.
    let mut rng = Rng(7);
    let (points, labels) = labelled_cloud(POSES[0], &mut rng);
    let mut swung = POSES[0];
    swung[0] += 1.0;
    let shapes = machine.filter_shapes(&swung).expect("four angles");
    let cloud = PointCloud::from_xyz(points.iter().map(|p| p.map(|c| c as f32)).collect());
    let kept = self_filter(&cloud, &Iso3::identity(), &shapes, 0.15).keep;
    let arm_removed = labels
        .iter()
        .zip(&kept)
        .filter(|(l, k)| **l && !**k)
        .count();
    let arm = labels.iter().filter(|l| **l).count();
    assert!(
        arm_removed * 2 < arm,
        "{arm_removed} of {arm} removed by a filter posed elsewhere"
    );
}

#[test]
fn the_equivalent_dh_table_filters_as_well() {
    // The same chain in [Molaei]'s convention: the swing link carries the boom pivot's offset (a 0.3,
    // d 0.35) and the 90° twist that turns the boom's axis to −y; cylinders round each link.
    let link = |a_m, alpha_rad, d_m| DhLink {
        a_m,
        alpha_rad,
        d_m,
        theta_offset_rad: 0.0,
    };
    let dh = [
        link(0.3, FRAC_PI_2, 0.35),
        link(BOOM_M, 0.0, 0.0),
        link(ARM_M, 0.0, 0.0),
        link(0.8, 0.0, 0.0),
    ];
    let machine =
        MachineDescription::from_dh("ex1", &NAMES, 1.4, &dh, &[], &[0.0, 0.4, 0.21, 0.73]);
    holds_the_goals(&machine, "DH");
}

#[test]
fn urdfs_the_filter_cannot_use_are_refused_naming_the_part() {
    let text = urdf("");
    let e = parse_urdf(&text, &["swing", "boom", "arm", "bucket"]).expect_err("other names");
    assert!(
        matches!(e, UrdfError::Joints(_)) && e.to_string().contains("\"boom\""),
        "{e}"
    );
    let branch = urdf(
        r#"<link name="thumb"/><joint name="thumb_joint" type="revolute"><parent link="arm_link"/>
           <child link="thumb"/><axis xyz="0 1 0"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint>"#,
    );
    let e = parse_urdf(&branch, &NAMES).expect_err("a branch");
    assert!(
        e.to_string().contains("arm_link") && e.to_string().contains("thumb_joint"),
        "{e}"
    );
    let slide = urdf("").replace(
        r#"name="ex1_arm_joint" type="revolute""#,
        r#"name="ex1_arm_joint" type="prismatic""#,
    );
    let e = parse_urdf(&slide, &NAMES).expect_err("prismatic");
    assert!(
        e.to_string().contains("ex1_arm_joint") && e.to_string().contains("prismatic"),
        "{e}"
    );
    let mesh = urdf("").replace(
        r#"<box size="0.6 1.2 0.8"/>"#,
        r#"<mesh filename="package://ex1/bucket.stl"/>"#,
    );
    let e = parse_urdf(&mesh, &NAMES).expect_err("mesh");
    assert!(
        e.to_string().contains("bucket_link") && e.to_string().contains("bucket.stl"),
        "{e}"
    );
    assert!(parse_urdf("<robot", &NAMES).is_err());
}

#[test]
fn the_urdf_s_tip_link_is_the_bucket_edge_and_gives_the_reach() {
    let machine = parse_urdf(&urdf(""), &NAMES).expect("reads");
    for q in [[0.3, 0.4, -1.3, -0.5], [-1.0, -0.2, -2.0, 0.6]] {
        let tip = machine
            .machine_from_tip_m(&q)
            .expect("four angles")
            .expect("the bucket_tip link");
        let [psi, boom, arm, bucket] = q;
        let [_, _, p2] = pivots(boom, arm);
        let want = on_link(psi, p2, boom + arm + bucket, 0.9, 0.0, 0.0);
        let d = (tip.coords - nalgebra::Vector3::from(want)).norm();
        assert!(d < 1e-9, "tip {tip} vs {want:?}");
    }
    // Farthest dig: boom, arm and bucket down to the ground (1.75 m below the boom pivot) within
    // limits, under the flat chain's 0.3 + 5.2 + 2.7 + 0.9 m; nearest 0.3 + 30 % of the boom.
    let [near, far] = machine.reach_m().expect("digs");
    assert!(far > 7.5 && far < 9.1, "far {far}");
    assert!((near - (0.3 + 0.3 * BOOM_M)).abs() < 1e-9, "near {near}");
    let mut no_tip = urdf("").replace(
        r#"<joint name="tip" type="fixed"><parent link="bucket_link"/><child link="bucket_tip"/><origin xyz="0.9 0 0"/></joint>"#,
        "",
    );
    no_tip = no_tip.replace(r#"<link name="bucket_tip"/>"#, "");
    let machine = parse_urdf(&no_tip, &NAMES).expect("reads");
    assert_eq!(machine.tip, None);
}

/// The corners of a box of `size` centred at `centre`, as STL triangles (two a face).
fn box_triangles(size: [f64; 3], centre: [f64; 3]) -> Vec<stl_io::Triangle> {
    let corner = |k: usize| {
        let s = |axis: usize| if k >> axis & 1 == 1 { 0.5 } else { -0.5 };
        stl_io::Vector::new([0, 1, 2].map(|a| (centre[a] + s(a) * size[a]) as f32))
    };
    // Faces of the unit cube by corner index (bit 0 x, bit 1 y, bit 2 z).
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .map(|t| stl_io::Triangle {
            normal: stl_io::Vector::new([0.0, 0.0, 0.0]),
            vertices: t.map(corner),
        })
        .collect()
}

#[test]
fn collision_meshes_become_their_hulls_and_filter_as_the_primitives_do() {
    let dir = tempfile::tempdir().expect("tempdir");
    let meshes = dir.path().join("ex1_description/meshes");
    std::fs::create_dir_all(&meshes).expect("dirs");
    // The boom as a binary STL in millimetres (scaled back by the URDF), the bucket as an OBJ whose
    // corners are bevelled: more vertices, the same hull within a few cm.
    let mut stl = std::fs::File::create(meshes.join("boom.stl")).expect("stl");
    stl_io::write_stl(
        &mut stl,
        box_triangles([5200.0, 600.0, 500.0], [2600.0, 0.0, 0.0]).iter(),
    )
    .expect("write stl");
    let mut obj = String::from("# bucket\n");
    for k in 0..8 {
        let s = |axis: usize| if k >> axis & 1 == 1 { 1.0 } else { -1.0 };
        let (x, y, z) = (0.5 + 0.3 * s(0), 0.6 * s(1), 0.4 * s(2));
        obj += &format!("v {x} {y} {z}\nv {} {y} {z}\n", x - 0.02 * s(0));
    }
    obj += "f 1 2 3\n";
    std::fs::write(meshes.join("bucket.obj"), obj).expect("obj");
    let text = urdf("")
        .replace(
            r#"<origin xyz="2.6 0 0"/><geometry><box size="5.2 0.6 0.5"/></geometry>"#,
            r#"<geometry><mesh filename="package://ex1_description/meshes/boom.stl" scale="0.001 0.001 0.001"/></geometry>"#,
        )
        .replace(
            r#"<origin xyz="0.5 0 0"/><geometry><box size="0.6 1.2 0.8"/></geometry>"#,
            r#"<geometry><mesh filename="../meshes/bucket.obj"/></geometry>"#,
        );
    assert!(text.matches("<mesh").count() == 2, "both replaced");
    let urdf_dir = dir.path().join("ex1_description/urdf");
    std::fs::create_dir_all(&urdf_dir).expect("dirs");
    std::fs::write(urdf_dir.join("ex1.urdf"), &text).expect("urdf");
    let machine =
        sitetwin_formats::urdf::read_urdf(&urdf_dir.join("ex1.urdf"), &NAMES).expect("reads");
    assert!(
        machine
            .solids
            .iter()
            .filter(|s| matches!(s.geometry, sitetwin_core::machine::Geometry::Hull { .. }))
            .count()
            == 2
    );
    holds_the_goals(&machine, "meshes");
    // A mesh that spans no volume is refused by name.
    std::fs::write(
        meshes.join("bucket.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n",
    )
    .expect("obj");
    let e =
        sitetwin_formats::urdf::read_urdf(&urdf_dir.join("ex1.urdf"), &NAMES).expect_err("flat");
    assert!(
        e.to_string().contains("bucket_link") && e.to_string().contains("no volume"),
        "{e}"
    );
}
