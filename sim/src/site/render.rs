//! The solids of the things on site, built from their true state: excavators (tracks, house, boom, arm,
//! bucket), trucks (chassis, cab, wheels, vessel walls and the heap inside), columns with formwork and
//! scaffolding, workers and mast poles.

use crate::columns::{Column, ColumnShape};
use crate::scene::{box_in, upright, Material, Object, Part, Shape};
use crate::truck::{Vessel, VesselConfig};
use nalgebra::{Point3, UnitQuaternion};
use sitetwin_core::machine::ExcavatorModel;
use sitetwin_core::Iso3;

/// Tracks, the house (turning with the swing) and the three link cylinders.
pub fn excavator(
    machine: u8,
    site_from_machine: &Iso3,
    model: &ExcavatorModel,
    machine_from_links: &[Iso3; 4],
    swing_rad: f64,
) -> Vec<Object> {
    let body = Part::MachineBody { machine };
    let mut out = Vec::new();
    for side in [-1.0, 1.0] {
        out.push(
            Object::new(
                box_in(site_from_machine, [0.0, side * 1.0, 0.4], [3.6, 0.6, 0.8]),
                Material::Rubber,
            )
            .with_part(body),
        );
    }
    // The house: above the tracks, below the cab LiDAR (2.8 m), turning about z with the swing.
    let house = site_from_machine
        * Iso3::from_parts(
            nalgebra::Translation3::identity(),
            UnitQuaternion::from_euler_angles(0.0, 0.0, swing_rad),
        );
    out.push(
        Object::new(
            box_in(&house, [-0.7, 0.0, 1.45], [2.6, 2.4, 1.1]),
            Material::Machine,
        )
        .with_part(body),
    );
    let joint = |k: usize| {
        let link: &Iso3 = &machine_from_links[k];
        Point3::from((site_from_machine * link).translation.vector)
    };
    let ends = [joint(0), joint(1), joint(2), joint(3)];
    for k in 0..3 {
        out.push(
            Object::new(
                Shape::Cylinder {
                    a_m: ends[k],
                    b_m: ends[k + 1],
                    radius_m: model.link_radius_m[k + 1].min(if k == 2 { 0.45 } else { 1.0 }),
                },
                Material::Machine,
            )
            .with_part(Part::MachineLink {
                machine,
                link: k as u8 + 1,
            }),
        );
    }
    out
}

/// Truck frame: x forward from the truck's centre, y left, z up from the ground. The vessel's inner floor is
/// at 1.5 m, its tailgate at x = −4.2 m.
pub fn truck_from_vessel(config: &VesselConfig) -> Iso3 {
    Iso3::translation(-4.2, -0.5 * config.inner_width_m, 1.5)
}

/// The vessel's four inner rim corners in the truck (template) frame, in order around the rim, and its floor
/// height there: the O_d and floor of \[OPERA\] §2.3.3 that a site file gives the loading analysis.
pub fn vessel_rim_in_truck(config: &VesselConfig) -> ([[f64; 3]; 4], f64) {
    let truck_from_vessel = truck_from_vessel(config);
    let (l, w, d) = (config.inner_length_m, config.inner_width_m, config.depth_m);
    let corners = [[0.0, 0.0], [l, 0.0], [l, w], [0.0, w]].map(|[x, y]| {
        let p = truck_from_vessel * Point3::new(x, y, d);
        [p.x, p.y, p.z]
    });
    (corners, truck_from_vessel.translation.vector.z)
}

/// Chassis, cab, wheels, vessel walls and floor, and the heap inside (the vessel's true fill).
pub fn truck(site_from_truck: &Iso3, vessel: &Vessel) -> Vec<Object> {
    let v = *vessel.config();
    let (len, wid, dep) = (v.inner_length_m, v.inner_width_m, v.depth_m);
    let mut out = vec![
        Object::new(
            box_in(site_from_truck, [0.0, 0.0, 1.05], [8.6, 2.0, 0.7]),
            Material::Machine,
        ),
        Object::new(
            box_in(site_from_truck, [2.9, 0.0, 2.3], [1.8, 2.4, 1.8]),
            Material::Machine,
        ),
    ];
    for x in [-3.0, -1.6, 3.0] {
        for y in [-1.05, 1.05] {
            let c = site_from_truck * Point3::new(x, y, 0.6);
            let axis = site_from_truck.rotation * nalgebra::Vector3::y() * 0.25;
            out.push(Object::new(
                Shape::Cylinder {
                    a_m: c - axis,
                    b_m: c + axis,
                    radius_m: 0.6,
                },
                Material::Rubber,
            ));
        }
    }
    let vessel_pose = site_from_truck * truck_from_vessel(&v);
    let wall = 0.08;
    let walls = [
        ([0.5 * len, -0.5 * wall, 0.5 * dep], [len, wall, dep]),
        ([0.5 * len, wid + 0.5 * wall, 0.5 * dep], [len, wall, dep]),
        ([-0.5 * wall, 0.5 * wid, 0.5 * dep], [wall, wid, dep]),
        (
            [len + 0.5 * wall, 0.5 * wid, 0.5 * dep + 0.3],
            [wall, wid, dep + 0.6],
        ),
        ([0.5 * len, 0.5 * wid, -0.5 * wall], [len, wid, wall]),
    ];
    for (center, size) in walls {
        out.push(Object::new(
            box_in(&vessel_pose, center, size),
            Material::Machine,
        ));
    }
    let (nx, ny, fill) = vessel.grid();
    if fill.iter().any(|&h| h > 0.0) {
        out.push(Object::new(
            Shape::Heap {
                site_from_grid: vessel_pose,
                cell_m: v.cell_m,
                nx,
                ny,
                heights_m: fill.to_vec().into(),
            },
            Material::Soil,
        ));
    }
    out
}

/// A column at its height on `day`, with formwork around a lift poured in the last `formwork_days`, and
/// scaffolding while it is being built.
pub fn column(column: &Column, ground_m: f64, day: f64, formwork_days: f64) -> Vec<Object> {
    let mut out = Vec::new();
    let h = column.true_height_at(day);
    let (hx, hy) = match column.shape {
        ColumnShape::Rect { width_m, depth_m } => (0.5 * width_m, 0.5 * depth_m),
        ColumnShape::Round { diameter_m } => (0.5 * diameter_m, 0.5 * diameter_m),
    };
    if h > 0.0 {
        out.push(Object::new(
            match column.shape {
                ColumnShape::Rect { width_m, depth_m } => box_in(
                    &Iso3::identity(),
                    [column.x_m, column.y_m, ground_m + 0.5 * h],
                    [width_m, depth_m, h],
                ),
                ColumnShape::Round { diameter_m } => {
                    upright(column.x_m, column.y_m, ground_m, h, 0.5 * diameter_m)
                }
            },
            Material::Concrete,
        ));
    }
    let recent = column
        .actual
        .iter()
        .rev()
        .find(|p| p.day <= day && day - p.day < formwork_days);
    if let Some(pour) = recent {
        let lift = pour.lift_m.min(h);
        out.push(Object::new(
            box_in(
                &Iso3::identity(),
                [column.x_m, column.y_m, ground_m + h - 0.5 * lift],
                [2.0 * hx + 0.12, 2.0 * hy + 0.12, lift],
            ),
            Material::Wood,
        ));
    }
    let started = column.actual.first().is_some_and(|p| p.day - 1.0 <= day);
    if started && h < column.design_height_m {
        let (ox, oy) = (hx + 0.7, hy + 0.7);
        let top = column.design_height_m + 1.0;
        for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            out.push(Object::new(
                upright(
                    column.x_m + sx * ox,
                    column.y_m + sy * oy,
                    ground_m,
                    top,
                    0.024,
                ),
                Material::Steel,
            ));
        }
        for z in [1.0, 2.0] {
            for (a, b) in [((-1.0, -1.0), (1.0, -1.0)), ((1.0, -1.0), (1.0, 1.0))] {
                let p = |(sx, sy): (f64, f64)| {
                    Point3::new(column.x_m + sx * ox, column.y_m + sy * oy, ground_m + z)
                };
                out.push(Object::new(
                    Shape::Cylinder {
                        a_m: p(a),
                        b_m: p(b),
                        radius_m: 0.024,
                    },
                    Material::Steel,
                ));
            }
        }
    }
    out
}

/// A person: 1.75 m tall, 0.25 m in radius.
pub fn worker(x_m: f64, y_m: f64, ground_m: f64) -> Object {
    Object::new(upright(x_m, y_m, ground_m, 1.75, 0.25), Material::Worker)
}

/// A mast's pole, up to just under its sensor.
pub fn mast_pole(x_m: f64, y_m: f64, ground_m: f64, height_m: f64) -> Object {
    Object::new(
        upright(x_m, y_m, ground_m, (height_m - 0.25).max(0.1), 0.08),
        Material::Steel,
    )
}
