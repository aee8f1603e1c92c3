//! The running filter: starting it, stepping it with each IMU sample, applying measurements in time order,
//! standstill and non-holonomic updates, and restarting it when it has diverged.

use super::{
    chi2, init, Fix, Pending, PoseEstimator, Running, INIT_WINDOW_NS, NHC_EVERY, RECENT,
    STILL_WINDOW,
};
use nalgebra::Vector3;
use sitetwin_core::ekf::{wrap_pi, yaw_of, Ekf, ImuReading};
use sitetwin_sim::GRAVITY_M_S2;
use std::collections::VecDeque;

/// 1σ of the zero velocity fused at standstill, m/s.
const STILL_VELOCITY_SIGMA_M_S: f64 = 0.01;

impl PoseEstimator {
    /// Starts the filter when the buffered data allow it, then replays the buffer through it.
    pub(super) fn try_start(&mut self) {
        let newest = self
            .init_imu
            .last()
            .map(|(t, _)| *t)
            .max(self.init_fixes.last().map(|f| f.stamp_ns))
            .unwrap_or(i64::MIN);
        let oldest = newest.saturating_sub(INIT_WINDOW_NS);
        self.init_imu.retain(|(t, _)| *t >= oldest);
        self.init_fixes.retain(|f| f.stamp_ns >= oldest);
        self.init_headings.retain(|h| h.stamp_ns >= oldest);
        let initial_yaw = self.restart_yaw.or_else(|| {
            self.config
                .initial_yaw_deg
                .filter(|_| self.metrics.reinitialisations == 0)
                .map(|y| {
                    (
                        y.to_radians(),
                        self.config.initial_yaw_sigma_deg.to_radians(),
                    )
                })
        });
        let Some(start) = init::start(
            &self.init_imu,
            &self.init_fixes,
            &self.init_headings,
            &self.lever_m,
            initial_yaw,
            self.config.init_baseline_m,
        ) else {
            return;
        };
        let imu = std::mem::take(&mut self.init_imu);
        let fixes = std::mem::take(&mut self.init_fixes);
        let headings = std::mem::take(&mut self.init_headings);
        let t0 = start.stamp_ns;
        let Some(last_imu) = imu
            .iter()
            .rev()
            .find(|(t, _)| *t <= t0)
            .or(imu.first())
            .map(|(_, r)| *r)
        else {
            return;
        };
        let ekf = Ekf::new(start.state, &start.sigma, self.config.imu, GRAVITY_M_S2);
        let ekf_pose = ekf.site_from_body();
        self.track.clear();
        self.motion_track.clear();
        let _ = self.track.push(t0, ekf.site_from_body());
        let _ = self.motion_track.push(t0, ekf.site_from_body());
        self.running = Some(Running {
            ekf,
            time_ns: t0,
            last_imu,
            samples: 0,
            rejections_in_row: 0,
            still: Vec::with_capacity(STILL_WINDOW),
            recent: VecDeque::with_capacity(RECENT),
            motion: ekf_pose,
        });
        self.restart_yaw = None;
        self.pending.clear();
        for f in fixes.into_iter().filter(|f| f.stamp_ns > t0) {
            self.measure(Pending::Fix(f));
        }
        for h in headings.into_iter().filter(|h| h.stamp_ns > t0) {
            self.measure(Pending::Heading(h));
        }
        for (t, r) in imu.into_iter().filter(|(t, _)| *t > t0) {
            self.route_imu(t, r);
        }
    }

    /// An IMU sample to the running filter or, before it starts, to the buffer.
    pub(super) fn route_imu(&mut self, stamp_ns: i64, reading: ImuReading) {
        if self.running.is_some() {
            self.step(stamp_ns, reading);
        } else if self.init_imu.last().is_some_and(|(t, _)| *t >= stamp_ns) {
            self.metrics.dropped_inputs += 1;
        } else {
            self.init_imu.push((stamp_ns, reading));
            // A start needs a fix, and fixes try on arrival; the IMU retries now and then (0.1 s at 200 Hz),
            // so a machine that waits long for its heading costs little.
            if self.init_imu.len().is_multiple_of(STILL_WINDOW) {
                self.try_start();
            }
        }
    }

    /// Queues a measurement until the IMU reaches its time, or applies it now if that time has passed.
    pub(super) fn measure(&mut self, m: Pending) {
        let Some(run) = &self.running else {
            return;
        };
        if m.stamp_ns() > run.time_ns {
            let at = self
                .pending
                .partition_point(|p| p.stamp_ns() <= m.stamp_ns());
            self.pending.insert(at, m);
        } else {
            self.apply(m);
        }
    }

    /// Propagates to `stamp_ns` through the measurements due by then (Solà eq 260 with the mean of the two
    /// readings around each interval).
    fn step(&mut self, stamp_ns: i64, reading: ImuReading) {
        let Some(run) = &self.running else {
            return;
        };
        if stamp_ns <= run.time_ns {
            self.metrics.dropped_inputs += 1;
            return;
        }
        let mean = ImuReading {
            gyro_rad_s: 0.5 * (run.last_imu.gyro_rad_s + reading.gyro_rad_s),
            accel_m_s2: 0.5 * (run.last_imu.accel_m_s2 + reading.accel_m_s2),
        };
        while let Some(m) = self
            .pending
            .front()
            .copied()
            .filter(|m| m.stamp_ns() <= stamp_ns)
        {
            self.pending.pop_front();
            self.predict_to(m.stamp_ns(), &mean);
            self.apply(m);
            if self.running.is_none() {
                // Restarted: this sample starts the new buffer.
                self.route_imu(stamp_ns, reading);
                return;
            }
        }
        self.predict_to(stamp_ns, &mean);
        let Some(run) = self.running.as_mut() else {
            return;
        };
        run.last_imu = reading;
        if run.recent.len() == RECENT {
            run.recent.pop_front();
        }
        run.recent.push_back(reading);
        run.samples += 1;
        self.metrics.imu_samples += 1;
        if self.config.nonholonomic_sigma_m_s > 0.0 && run.samples.is_multiple_of(NHC_EVERY) {
            let sigma = [
                self.config.nonholonomic_sigma_m_s,
                self.config.nonholonomic_vertical_sigma_m_s.max(1e-3),
            ];
            run.ekf.update_nonholonomic(sigma, chi2(2));
        }
        run.still.push(reading);
        if run.still.len() == STILL_WINDOW {
            let window_s = STILL_WINDOW as f64 * 5e-3;
            if is_still(run, &self.config) {
                let mean_gyro = run.still.iter().map(|r| r.gyro_rad_s).sum::<Vector3<f64>>()
                    / STILL_WINDOW as f64;
                let rate_sigma = (self.config.imu.gyro_rad_s_sqrt_hz / window_s.sqrt()).max(2e-5);
                let u = run.ekf.update_standstill(
                    &mean_gyro,
                    STILL_VELOCITY_SIGMA_M_S,
                    rate_sigma,
                    chi2(6),
                );
                self.metrics.standstill_updates += u64::from(u.accepted);
            }
            run.still.clear();
        }
        let _ = self.track.push(run.time_ns, run.ekf.site_from_body());
    }

    fn predict_to(&mut self, stamp_ns: i64, mean: &ImuReading) {
        let Some(run) = self.running.as_mut() else {
            return;
        };
        if stamp_ns > run.time_ns {
            let before = run.ekf.site_from_body();
            run.ekf
                .predict(mean, (stamp_ns - run.time_ns) as f64 * 1e-9);
            run.time_ns = stamp_ns;
            let after = run.ekf.site_from_body();
            // The motion track moves by the prediction only: no steps at updates.
            run.motion *= before.inverse() * after;
            let _ = self.track.push(stamp_ns, after);
            let _ = self.motion_track.push(stamp_ns, run.motion);
        }
    }

    /// Applies a measurement at the filter's time; one from the past has its residual taken against the
    /// trajectory at its own time (the motion since is added to it).
    fn apply(&mut self, m: Pending) {
        let Some(run) = self.running.as_ref() else {
            return;
        };
        let now = run.ekf.site_from_body();
        let then = if m.stamp_ns() < run.time_ns {
            match self.track.pose_at(m.stamp_ns()) {
                Ok(p) => p,
                Err(_) => {
                    self.metrics.dropped_inputs += 1;
                    return;
                }
            }
        } else {
            now
        };
        let lever = self.lever_m;
        let config = &self.config;
        let Some(run) = self.running.as_mut() else {
            return;
        };
        match m {
            Pending::Fix(fix) => {
                let shift =
                    (now * nalgebra::Point3::from(lever)) - (then * nalgebra::Point3::from(lever));
                let u = run.ekf.update_position(
                    &(fix.site_m + shift),
                    &lever,
                    &fix.sigma_m,
                    config.gnss_gate_chi2,
                );
                if u.accepted {
                    self.metrics.gnss_accepted += 1;
                    run.rejections_in_row = 0;
                } else {
                    self.metrics.gnss_rejected += 1;
                    run.rejections_in_row += 1;
                    if run.rejections_in_row >= config.reinit_after_rejections.max(1) {
                        self.restart(fix);
                        return;
                    }
                }
            }
            Pending::Heading(h) => {
                let yaw = h.yaw_rad + wrap_pi(yaw_of(&now.rotation) - yaw_of(&then.rotation));
                let u = run.ekf.update_heading(yaw, h.sigma_rad, chi2(1));
                self.metrics.headings_accepted += u64::from(u.accepted);
            }
            Pending::Pose(_, site_from_machine) => {
                let shifted = now * then.inverse() * site_from_machine;
                run.ekf.update_pose(
                    &shifted,
                    config.source_pose_sigma_m,
                    config.source_pose_sigma_deg.to_radians(),
                    chi2(6),
                );
            }
        }
        if let Some(run) = &self.running {
            let _ = self.track.push(run.time_ns, run.ekf.site_from_body());
        }
    }

    /// The filter has diverged: start again from `fix`, keeping its yaw as a loose hint.
    fn restart(&mut self, fix: Fix) {
        if let Some(run) = self.running.take() {
            let sigma = (3.0 * run.ekf.yaw_sigma_rad()).max(10f64.to_radians());
            self.restart_yaw = Some((yaw_of(&run.ekf.state.site_from_body), sigma));
        }
        self.metrics.reinitialisations += 1;
        self.pending.clear();
        self.track.clear();
        self.motion_track.clear();
        self.init_imu.clear();
        self.init_headings.clear();
        self.init_fixes = vec![fix];
    }
}

/// Standstill: slow by the estimate, and the IMU window quiet (rate at the bias, small spreads).
fn is_still(run: &Running, config: &super::PoseConfig) -> bool {
    if run.ekf.state.velocity_m_s.norm() >= config.standstill_speed_m_s {
        return false;
    }
    let n = run.still.len() as f64;
    let mean =
        |f: &dyn Fn(&ImuReading) -> Vector3<f64>| run.still.iter().map(f).sum::<Vector3<f64>>() / n;
    let spread = |f: &dyn Fn(&ImuReading) -> Vector3<f64>, m: Vector3<f64>| {
        let var = run
            .still
            .iter()
            .map(|r| (f(r) - m).map(|d| d * d))
            .sum::<Vector3<f64>>()
            / n;
        var.map(f64::sqrt).max()
    };
    let gyro = |r: &ImuReading| r.gyro_rad_s;
    let accel = |r: &ImuReading| r.accel_m_s2;
    let (mg, ma) = (mean(&gyro), mean(&accel));
    (mg - run.ekf.state.gyro_bias_rad_s).amax() < config.standstill_gyro_rad_s
        && spread(&gyro, mg) < config.standstill_gyro_rad_s
        && spread(&accel, ma) < config.standstill_accel_m_s2
}
