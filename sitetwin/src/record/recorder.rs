//! `sitetwin sim record`: runs a scenario and writes its bag, site file, designs and truth.
//!
//! The loop takes the simulator's frames in capture order. Before each frame the truth sampler
//! steps the world to every sample time up to the frame's (the physics grid is fixed, so this
//! changes no frame); then the frame becomes a `PointCloud2`, and a machine's primary frame also
//! brings its joint, IMU and GNSS readings and its pose.

use super::bag::{Message, OrderedBag};
use super::designs::write_designs;
use super::messages::{self, MachineTopics};
use super::sampler::TruthSampler;
use super::site_toml::SiteToml;
use super::tables::write_truth;
use super::RecordArgs;
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use nalgebra::{Translation3, UnitQuaternion};
use sitetwin_core::Iso3;
use sitetwin_sim::site::{stamp_ns, Mount, SensorFrame, SensorInfo, SiteSim};
use std::collections::BTreeMap;
use std::time::Instant;

/// The excavator whose joint, IMU and GNSS streams travel with sensor `k`'s frames: its cab
/// LiDAR, or its arm sensor when it has no cab LiDAR (as the simulator assigns them).
fn primary_of(sensors: &[SensorInfo], k: usize) -> Option<usize> {
    match sensors.get(k)?.mount {
        Mount::Cab { machine } => Some(machine),
        Mount::Arm { machine } => {
            let has_cab = sensors.iter().any(|s| s.mount == Mount::Cab { machine });
            (!has_cab).then_some(machine)
        }
        Mount::Mast { .. } => None,
    }
}

/// Each mast's base in the site frame, on the ground under its foot and turned by its heading:
/// what the mast's installation survey states.
fn site_from_masts(sim: &SiteSim) -> Vec<(String, Iso3)> {
    let world = sim.world();
    let terrain = world.terrain();
    let mast = |m: &sitetwin_sim::site::MastConfig| {
        let [x, y] = m.position_m;
        let translation = Translation3::new(x, y, terrain.height_at(x, y));
        let yaw = UnitQuaternion::from_euler_angles(0.0, 0.0, m.yaw_deg.to_radians());
        (m.id.clone(), Iso3::from_parts(translation, yaw))
    };
    world.config().masts.iter().map(mast).collect()
}

fn push_frame(
    bag: &mut OrderedBag,
    sim: &SiteSim,
    frame: &SensorFrame,
    primary: Option<usize>,
) -> anyhow::Result<()> {
    let info = &sim.sensors()[frame.sensor];
    let cloud = messages::cloud(frame, &info.frame_id)
        .with_context(|| format!("{} frame {}", info.source, frame.index))?;
    let topic = messages::points_topic(&info.source);
    bag.push(&topic, frame.stamp_ns, Message::Cloud(cloud));
    let Some(m) = primary else { return Ok(()) };
    let Some(e) = sim.world().config().excavators.get(m) else {
        return Ok(());
    };
    let t = MachineTopics::new(&e.id);
    for r in &frame.joints {
        bag.push(
            &t.joint_states,
            r.stamp_ns,
            Message::Joints(messages::joint_state(r)),
        );
    }
    for s in &frame.imu {
        let imu = messages::imu(s, &e.imu, &t.imu_frame);
        bag.push(&t.imu, s.stamp_ns, Message::Imu(imu));
    }
    for f in &frame.gnss {
        let fix = messages::nav_sat_fix(f, &t.gnss_frame);
        bag.push(&t.gnss, f.stamp_ns, Message::Fix(fix));
    }
    let pose = messages::pose_stamped(frame.stamp_ns, &frame.site_from_machine);
    bag.push(&t.pose, frame.stamp_ns, Message::Pose(pose));
    Ok(())
}

fn metadata(sim: &SiteSim) -> BTreeMap<String, String> {
    let c = sim.world().config();
    let o = c.site_origin;
    BTreeMap::from([
        ("scenario".into(), c.name.clone()),
        ("seed".into(), c.seed.to_string()),
        ("duration_s".into(), c.duration_s.to_string()),
        ("site_frame".into(), messages::SITE_FRAME.into()),
        ("site_origin_lat_deg".into(), o.lat_deg.to_string()),
        ("site_origin_lon_deg".into(), o.lon_deg.to_string()),
        ("site_origin_height_m".into(), o.height_m.to_string()),
        (
            "generator".into(),
            format!("sitetwin {}", env!("CARGO_PKG_VERSION")),
        ),
    ])
}

fn progress(total: u64, hidden: bool) -> ProgressBar {
    let bar = match hidden {
        true => ProgressBar::hidden(),
        false => ProgressBar::new(total),
    };
    let template = "{spinner} recording {pos}/{len} frames [{elapsed_precise}] {wide_bar} {eta}";
    bar.set_style(
        ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// Records the scenario of `args`.
pub fn run(args: &RecordArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    let mut sim = args.run.open()?;
    let out = &args.out;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let files = write_designs(out, sim.world())?;
    // The surveyor's calibration, from the control points as the world stands at the start.
    let (frame, _) = crate::site_frame::surveyed(sim.world(), &args.run.frame()?)?;
    if frame.site_calibration.is_some() {
        let points = sim.world().control_points().unwrap_or_default();
        let path = out.join("control_points.csv");
        std::fs::write(&path, crate::site_frame::control_points_csv(&points))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    let sensors = sim.sensors().to_vec();
    let mut truth = TruthSampler::new(sim.world_mut(), &sensors);

    let bag_name = format!("{}.mcap", args.run.scenario);
    let (bag_path, tmp_path) = (out.join(&bag_name), out.join(format!(".{bag_name}.tmp")));
    let mut bag = OrderedBag::create(&tmp_path, metadata(&sim))
        .with_context(|| format!("creating {}", tmp_path.display()))?;
    let t0 = stamp_ns(0.0);
    let excavators = &sim.world().config().excavators;
    let tf = messages::tf_static(t0, &sensors, excavators, &site_from_masts(&sim));
    bag.push("/tf_static", t0, Message::Tf(tf));
    // Latest primary-frame stamp per excavator that has a primary sensor.
    let mut latest: BTreeMap<usize, i64> = (0..sensors.len())
        .filter_map(|k| primary_of(&sensors, k))
        .map(|m| (m, i64::MIN))
        .collect();
    let bar = progress(sim.frame_count(), args.json);
    let mut frames = 0u64;
    while let Some((_, t_s)) = sim.peek() {
        truth.sample_through(sim.world_mut(), t_s, true);
        let Some(frame) = sim.next_frame() else { break };
        truth.observe_frame(&frame, &sensors[frame.sensor]);
        let primary = primary_of(&sensors, frame.sensor);
        push_frame(&mut bag, &sim, &frame, primary)?;
        if let Some(m) = primary {
            latest.insert(m, frame.stamp_ns);
        }
        bag.flush_through(latest.values().copied().min().unwrap_or(i64::MAX))?;
        frames += 1;
        bar.inc(1);
    }
    bar.finish_and_clear();
    let duration_s = sim.world().config().duration_s;
    truth.sample_through(sim.world_mut(), duration_s, false);
    let topics = bag.finish()?;
    std::fs::rename(&tmp_path, &bag_path)
        .with_context(|| format!("renaming {} to {}", tmp_path.display(), bag_path.display()))?;
    let rows = write_truth(out, &truth.rows)?;
    let mut site = SiteToml::new(&sim, &bag_name, &files, &truth.rows.spheres);
    site.site_crs = frame.site_crs;
    site.site_calibration = frame.site_calibration;
    let toml_path = out.join("site.toml");
    let text = toml::to_string_pretty(&site).context("serialising site.toml")?;
    std::fs::write(&toml_path, text).with_context(|| format!("writing {}", toml_path.display()))?;

    let bag_bytes = std::fs::metadata(&bag_path).map(|m| m.len()).unwrap_or(0);
    let summary = super::Summary {
        scenario: args.run.scenario.clone(),
        seed: args.run.seed,
        duration_s,
        out: out.display().to_string(),
        bag: bag_name,
        bag_bytes,
        frames,
        topics,
        truth_rows: rows.into_iter().map(|(k, v)| (k.to_owned(), v)).collect(),
        wall_s: started.elapsed().as_secs_f64(),
    };
    summary.print(args.json);
    Ok(())
}
