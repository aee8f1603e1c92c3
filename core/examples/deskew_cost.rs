//! Cost per point of de-skew, without criterion: `cargo run --release -p sitetwin-core --example deskew_cost`.
//!
//! A Livox Horizon-sized frame (24 000 points over 100 ms) swept by a sensor moving at 2 m/s and turning at
//! 0.5 rad/s, de-skewed with 5 ms knots (the edge default), with 1 ms knots, with a SLERP per point, and, as
//! the floor, one rigid transform of the whole frame. Prints the best of several runs.

use nalgebra::{Translation3, UnitQuaternion};
use sitetwin_core::deskew::{deskew_exact, deskew_to_site, interpolate, TrackError};
use sitetwin_core::{transform_cloud, Iso3, PointCloud};
use std::hint::black_box;
use std::time::Instant;

const POINTS: usize = 24_000;
const RUNS: usize = 50;

fn main() {
    let start = Iso3::from_parts(
        Translation3::new(5.0, -3.0, 2.5),
        UnitQuaternion::from_euler_angles(0.02, -0.25, 0.7),
    );
    let end = Iso3::from_parts(
        Translation3::new(5.2, -3.0, 2.51),
        UnitQuaternion::from_euler_angles(0.02, -0.25, 0.75),
    );
    // A pose source as cheap as a track lookup: one interpolation between the frame's end poses.
    let site_from_sensor = |t_ns: i64| -> Result<Iso3, TrackError> {
        Ok(interpolate(&start, &end, t_ns as f64 / 1e8))
    };
    let xyz = (0..POINTS)
        .map(|i| {
            let a = i as f32 * 0.37;
            let r = 5.0 + (i % 55) as f32;
            [r * a.cos(), r * a.sin(), 0.3 * a.sin()]
        })
        .collect();
    let cloud = PointCloud::from_xyz(xyz);
    let offsets: Vec<f32> = (0..POINTS)
        .map(|i| 0.1 * i as f32 / POINTS as f32)
        .collect();
    let time = |f: &dyn Fn() -> PointCloud| {
        (0..RUNS)
            .map(|_| {
                let t = Instant::now();
                black_box(f());
                t.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min)
    };
    let knots_5ms = time(&|| {
        deskew_to_site(&cloud, &offsets, 0, site_from_sensor, 5_000_000).unwrap_or_default()
    });
    let knots_1ms = time(&|| {
        deskew_to_site(&cloud, &offsets, 0, site_from_sensor, 1_000_000).unwrap_or_default()
    });
    let exact = time(&|| deskew_exact(&cloud, &offsets, 0, site_from_sensor).unwrap_or_default());
    let rigid = time(&|| transform_cloud(&start, &cloud));
    println!("{:<28} {:>10} {:>12}", "method", "ns/point", "Mpoints/s");
    for (name, s) in [
        ("knots 5 ms (edge default)", knots_5ms),
        ("knots 1 ms", knots_1ms),
        ("SLERP per point", exact),
        ("one rigid transform", rigid),
    ] {
        let ns = s * 1e9 / POINTS as f64;
        println!("{name:<28} {ns:>10.2} {:>12.1}", 1e3 / ns);
    }
}
