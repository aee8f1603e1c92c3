//! Calibrations the hub publishes for this source, applied to the frames' `site_from_sensor`.
//!
//! The agent listens on its own `.../edge/<source>/calibration` key. A `SensorCalibration` of parent
//! - SITE replaces the sensor's whole `site_from_sensor` (a fixed mast's `site_from_lidar`);
//! - MACHINE replaces `machine_from_sensor` (a cab sensor's extrinsic; de-skew and the self-filter use it
//!   too, as they read the frame's extrinsic);
//! - SITE_CORRECTION left-multiplies the frame's `site_from_machine · machine_from_sensor`
//!   (`corrected_site_from_reported_site`, the hub's drift correction of a moving machine).
//!
//! Each kind replaces the previous one of its kind. Frames carry the `stamp_ns` of the newest calibration
//! applied (`CloudFrame.calibration_stamp_ns`), so the hub applies only what they do not include. A
//! message that does not decode, names another site or source, is not finite, or is older than the one
//! applied is refused: counted and logged at WARN (older ones at DEBUG), never fatal.

use sitetwin_core::Iso3;
use sitetwin_proto::msg::{CalibrationParent, SensorCalibration};
use sitetwin_proto::WireMessage;

/// The calibrations in force for one source.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AppliedCalibration {
    /// Replaces the whole `site_from_sensor` (parent SITE).
    pub site_from_sensor: Option<Iso3>,
    /// Replaces `machine_from_sensor` (parent MACHINE).
    pub machine_from_sensor: Option<Iso3>,
    /// Left-multiplies the site pose (parent SITE_CORRECTION).
    pub site_correction: Option<Iso3>,
    /// Stamp of the newest calibration applied, ns (0: none).
    pub stamp_ns: i64,
    /// Calibrations applied.
    pub applied: u64,
    /// Calibration messages refused.
    pub refused: u64,
}

impl AppliedCalibration {
    /// Takes one calibration message for `site`/`source`; refusals are counted and logged.
    pub fn take(&mut self, site: &str, source: &str, bytes: &[u8]) {
        match self.check(site, source, bytes) {
            Ok(Some(c)) => {
                let pose = c.parent_from_sensor;
                match c.parent {
                    CalibrationParent::Site => self.site_from_sensor = Some(pose),
                    CalibrationParent::Machine => self.machine_from_sensor = Some(pose),
                    CalibrationParent::SiteCorrection => self.site_correction = Some(pose),
                }
                self.stamp_ns = c.stamp_ns;
                self.applied += 1;
                let t = pose.translation.vector;
                tracing::info!(
                    source,
                    parent = ?c.parent,
                    method = c.method,
                    residual_mm = c.residual_m * 1e3,
                    stamp_ns = c.stamp_ns,
                    x_m = t.x,
                    y_m = t.y,
                    z_m = t.z,
                    "applying calibration"
                );
            }
            Ok(None) => {}
            Err(reason) => {
                self.refused += 1;
                tracing::warn!(source, "calibration refused: {reason}");
            }
        }
    }

    /// The calibration in `bytes` if it is for this source and newer than the one applied.
    fn check(
        &self,
        site: &str,
        source: &str,
        bytes: &[u8],
    ) -> Result<Option<SensorCalibration>, String> {
        let c = SensorCalibration::decode(bytes).map_err(|e| e.to_string())?;
        if c.site != site || c.source != source {
            return Err(format!("it is for {}/{}", c.site, c.source));
        }
        let finite = c
            .parent_from_sensor
            .to_homogeneous()
            .iter()
            .all(|v| v.is_finite());
        if !finite {
            return Err("its pose is not finite".into());
        }
        if c.stamp_ns <= self.stamp_ns {
            tracing::debug!(
                source,
                stamp_ns = c.stamp_ns,
                "calibration not newer; ignored"
            );
            return Ok(None);
        }
        Ok(Some(c))
    }

    /// The extrinsic to use: the calibrated one (parent MACHINE) or the frame's.
    pub fn machine_from_sensor(&self, frame_machine_from_sensor: &Iso3) -> Iso3 {
        self.machine_from_sensor
            .unwrap_or(*frame_machine_from_sensor)
    }

    /// The frame's `site_from_sensor` with the calibrations applied.
    pub fn site_from_sensor(&self, site_from_machine: &Iso3, machine_from_sensor: &Iso3) -> Iso3 {
        let base = self
            .site_from_sensor
            .unwrap_or_else(|| site_from_machine * self.machine_from_sensor(machine_from_sensor));
        self.site_correction.map_or(base, |c| c * base)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn calibration(parent: CalibrationParent, pose: Iso3, stamp_ns: i64) -> Vec<u8> {
        SensorCalibration {
            site: "s".into(),
            source: "ex1".into(),
            sensor_frame_id: "ex1/lidar".into(),
            stamp_ns,
            parent,
            parent_from_sensor: pose,
            covariance: None,
            method: "gicp".into(),
            residual_m: 0.1,
        }
        .encode()
    }

    #[test]
    fn each_parent_applies_as_documented_and_stale_or_foreign_messages_do_not() {
        let machine = Iso3::translation(10.0, 5.0, 0.0);
        let mount = Iso3::translation(0.0, 0.0, 2.0);
        let mut a = AppliedCalibration::default();
        assert_eq!(a.site_from_sensor(&machine, &mount), machine * mount);
        let c = Iso3::translation(0.05, -0.02, 0.01);
        a.take(
            "s",
            "ex1",
            &calibration(CalibrationParent::SiteCorrection, c, 5),
        );
        assert_eq!(a.site_from_sensor(&machine, &mount), c * machine * mount);
        let m = Iso3::translation(0.0, 0.1, 2.0);
        a.take("s", "ex1", &calibration(CalibrationParent::Machine, m, 6));
        assert_eq!(a.site_from_sensor(&machine, &mount), c * machine * m);
        assert_eq!((a.applied, a.stamp_ns), (2, 6));
        // Older, foreign and garbage: nothing changes; the last two are counted.
        a.take("s", "ex1", &calibration(CalibrationParent::Site, m, 4));
        a.take("s", "ex2", &calibration(CalibrationParent::Site, m, 9)[..]);
        a.take("s", "ex1", b"not a calibration");
        assert_eq!((a.applied, a.refused, a.stamp_ns), (2, 2, 6));
        let site = Iso3::translation(1.0, 2.0, 3.0);
        a.take("s", "ex1", &calibration(CalibrationParent::Site, site, 7));
        assert_eq!(a.site_from_sensor(&machine, &mount), c * site);
    }
}
