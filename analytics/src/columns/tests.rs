use super::*;
use crate::notify::NotifyConfig;
use sitetwin_core::columns::Section;

const H: i64 = 3_600_000_000_000;

fn model(id: &str, x: f64, section: Section) -> ColumnModel {
    ColumnModel {
        id: id.into(),
        global_id: String::new(),
        base_site_m: [x, 0.0, 5.0],
        yaw_rad: 0.4,
        section,
        design_height_m: 3.0,
    }
}

/// A scan of `m` built to `height_m` by a source whose points are shifted by `shift_m`: sides every 4 cm in
/// rows 5 cm apart, the top face, and the ground around, each with ±4 mm of deterministic jitter.
fn scan(m: &ColumnModel, height_m: f64, shift_m: [f64; 3]) -> Vec<[f32; 3]> {
    let mut out = Vec::new();
    let mut k = 0u32;
    let mut jitter = || {
        k = k.wrapping_mul(1_103_515_245).wrapping_add(12_345);
        (f64::from(k >> 16 & 0xff) / 255.0 - 0.5) * 0.008
    };
    let put = |x: f64, y: f64, z: f64, out: &mut Vec<[f32; 3]>| {
        let p = m.site_from_column(&nalgebra::Point3::new(x, y, z));
        out.push([
            (p.x + shift_m[0]) as f32,
            (p.y + shift_m[1]) as f32,
            (p.z + shift_m[2]) as f32,
        ]);
    };
    let [hx, hy] = m.section.half_extents_m();
    let mut z = 0.0;
    while z <= height_m {
        for i in 0..64 {
            let a = f64::from(i) * std::f64::consts::TAU / 64.0;
            let (c, s) = (a.cos(), a.sin());
            let (x, y) = match m.section {
                Section::Round { .. } => (hx * c, hx * s),
                Section::Rect { .. } => {
                    let t = (c.abs() / hx).max(s.abs() / hy);
                    (c / t, s / t)
                }
            };
            let j = 1.0 + jitter() / hx;
            put(x * j, y * j, z, &mut out);
        }
        z += 0.05;
    }
    for i in -12..=12 {
        for j in -12..=12 {
            let (x, y) = (f64::from(i) * 0.025, f64::from(j) * 0.025);
            let inside = match m.section {
                Section::Round { .. } => x.hypot(y) < hx,
                Section::Rect { .. } => x.abs() < hx && y.abs() < hy,
            };
            if inside && height_m > 0.0 {
                put(x, y, height_m + jitter(), &mut out);
            }
        }
    }
    for i in -25..=25 {
        for j in -25..=25 {
            let (x, y) = (f64::from(i) * 0.1, f64::from(j) * 0.1);
            // The ground around, and where the column will stand while it is not there.
            if x.hypot(y) > hx.max(hy) + 0.4 || height_m <= 0.0 {
                put(x, y, jitter(), &mut out);
            }
        }
    }
    out
}

/// Two sources scan two columns hourly; source B's scans of hour 1 arrive after source A's of hour 2 (held
/// for its registration), and B is 4 cm off. Each scan is one epoch of both sources, measured within 2 mm
/// per metre; the status follows the plan and the change to `ahead` is notified once.
#[tokio::test]
async fn epochs_gather_late_sources_and_heights_follow_the_truth() {
    let models = vec![
        model(
            "A1",
            0.0,
            Section::Rect {
                width_m: 0.5,
                depth_m: 0.4,
            },
        ),
        model("R1", 6.0, Section::Round { diameter_m: 0.5 }),
    ];
    // A1 planned to 1.5 m at hour 1 and 3 m at hour 3; R1 to 3 m at hour 3.
    let plans = vec![
        vec![
            PlannedLift {
                start_ns: H,
                finish_ns: H,
                top_m: 1.5,
            },
            PlannedLift {
                start_ns: 3 * H,
                finish_ns: 3 * H,
                top_m: 3.0,
            },
        ],
        vec![PlannedLift {
            start_ns: 3 * H,
            finish_ns: 3 * H,
            top_m: 3.0,
        }],
    ];
    let config = ColumnsConfig {
        sources: vec!["a".into(), "b".into()],
        ifc: "model.ifc".into(),
        // Every cloud here arrives at wall time 0: no settling.
        epoch_settle_s: 0.0,
        ..ColumnsConfig::default()
    };
    let notifier = Notifier::start(NotifyConfig::default()).expect("a log notifier");
    let mut c = Columns::new("s", config, models.clone(), plans, Some(notifier));
    // True heights per hour: A1 1.5 then 3.0 (ahead at hour 2); R1 0 then 2.0.
    let truth = |hour: i64, k: usize| match (k, hour) {
        (0, 1) => 1.5,
        (0, _) => 3.0,
        (_, 1) => 0.0,
        _ => 2.0,
    };
    let feed = |c: &mut Columns, source: &str, hour: i64, shift: [f64; 3]| {
        for (k, m) in models.iter().enumerate() {
            c.on_cloud(
                source,
                hour * H + k as i64,
                0,
                &scan(m, truth(hour, k), shift),
            );
        }
    };
    feed(&mut c, "a", 1, [0.0; 3]);
    feed(&mut c, "a", 2, [0.0; 3]);
    assert!(c.history().is_empty(), "hour 1 waits for b");
    feed(&mut c, "b", 1, [0.04, -0.02, 0.01]);
    feed(&mut c, "b", 2, [0.04, -0.02, 0.01]);
    assert_eq!(
        c.epochs(),
        1,
        "hour 1 is measured once b has moved past it; hour 2 is not past yet"
    );
    c.finish();
    assert_eq!(c.epochs(), 2);
    // A start is written once the next epoch confirms it (R1's at the end of the input): by time.
    let mut rows = c.history().to_vec();
    rows.sort_by(|a, b| (a.time_ns, &a.column_id).cmp(&(b.time_ns, &b.column_id)));
    assert_eq!(rows.len(), 4);
    for r in &rows {
        let hour = r.time_ns / H;
        let k = usize::from(r.column_id == "R1");
        let t = truth(hour, k);
        assert_eq!(r.sources, 2, "{r:?}");
        let bound = (0.002 * t).max(1e-9);
        assert!(
            (r.height_m - t).abs() <= bound,
            "{} at hour {hour}: {} vs {t}",
            r.column_id,
            r.height_m
        );
    }
    let status: Vec<(&str, &str)> = rows
        .iter()
        .map(|r| (r.column_id.as_str(), r.status))
        .collect();
    assert_eq!(
        status,
        [
            ("A1", "on_schedule"),
            ("R1", "not_started"),
            ("A1", "complete"),
            ("R1", "ahead"),
        ]
    );
    c.finish_notifications().await;
    let sent: Vec<(&str, &str)> = c
        .deliveries()
        .iter()
        .map(|n| (n.column_id.as_str(), n.status.as_str()))
        .collect();
    assert_eq!(
        sent,
        [("R1", "ahead")],
        "complete is not notified without on_complete"
    );
}

/// A frame resent after later ones (its first send lost on a congested link) arrives out of capture order:
/// within `epoch_settle_s` of wall time it still joins its scan; without the settling its epoch was already
/// measured and it is counted late (the third-party replay lost a mast from an epoch this way).
#[test]
fn a_resent_cloud_out_of_order_joins_its_epoch_within_the_settling_time() {
    let m = model("A1", 0.0, Section::Round { diameter_m: 0.5 });
    let run = |settle_s: f64| {
        let config = ColumnsConfig {
            sources: vec!["a".into(), "b".into()],
            ifc: "model.ifc".into(),
            epoch_settle_s: settle_s,
            ..ColumnsConfig::default()
        };
        let mut c = Columns::new("s", config, vec![m.clone()], vec![Vec::new()], None);
        let s = 1_000_000_000i64;
        let cloud = scan(&m, 1.5, [0.0; 3]);
        // Wall clock: a's hour 1 at 0 s is lost, b's hour 1 at 1 s, both hour 2 at 2 s, a's resend at 12 s.
        c.on_cloud("b", H, s, &cloud);
        c.on_cloud("a", 2 * H, 2 * s, &cloud);
        c.on_cloud("b", 2 * H, 2 * s, &cloud);
        c.on_cloud("a", H, 12 * s, &cloud);
        // Hour 3, a minute later: hours 1 and 2 are past and settled.
        c.on_cloud("a", 3 * H, 72 * s, &cloud);
        c.on_cloud("b", 3 * H, 72 * s, &cloud);
        c.finish();
        let hour1: Vec<u64> = c
            .history()
            .iter()
            .filter(|r| r.time_ns / H == 1)
            .map(|r| r.sources)
            .collect();
        (c.late_clouds(), hour1)
    };
    assert_eq!(run(35.0), (0, vec![2]));
    let (late, hour1) = run(0.0);
    assert_eq!(late, 1);
    assert!(hour1.contains(&1), "{hour1:?}");
}
