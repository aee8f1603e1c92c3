//! Which names of a machine's `JointState` messages are its swing, boom, arm and bucket joints: a real
//! driver says `ex1_boom_joint` or `boom_joint`, in any order, with joints of its own besides.

use serde::{Deserialize, Serialize};
use sitetwin_core::machine::JOINT_NAMES;

/// The `JointState` name of each joint the kinematics use (`[input] joint_map`; in a site file
/// `[[machines]] joint_map = { swing = "…", boom = "…", arm = "…", bucket = "…" }`). Default: the names
/// themselves, as the simulator records them.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JointMap {
    /// The swing (slew) joint.
    pub swing: String,
    /// The boom joint.
    pub boom: String,
    /// The arm (stick) joint.
    pub arm: String,
    /// The bucket joint.
    pub bucket: String,
}

impl Default for JointMap {
    fn default() -> Self {
        let [swing, boom, arm, bucket] = JOINT_NAMES.map(String::from);
        Self {
            swing,
            boom,
            arm,
            bucket,
        }
    }
}

/// A `JointState` that lacks a mapped joint.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "JointState lacks {}; it has {present:?} (map the machine's joint names with joint_map)",
    missing.iter().map(|(joint, name)| format!("{joint} ({name:?})")).collect::<Vec<_>>().join(", ")
)]
pub struct MissingJoints {
    /// Each missing joint and the name it is mapped to.
    pub missing: Vec<(&'static str, String)>,
    /// The names the message had.
    pub present: Vec<String>,
}

impl JointMap {
    /// The mapped names in swing, boom, arm, bucket order.
    pub fn names(&self) -> [&str; 4] {
        [&self.swing, &self.boom, &self.arm, &self.bucket].map(String::as_str)
    }

    /// Why the map cannot be used: an empty name, or one name for two joints.
    pub fn validate(&self) -> Result<(), String> {
        let names = self.names();
        for (joint, name) in JOINT_NAMES.iter().zip(names) {
            if name.trim().is_empty() {
                return Err(format!("joint_map.{joint} is empty"));
            }
            if let Some(other) = JOINT_NAMES
                .iter()
                .zip(names)
                .find(|(j, n)| *n == name && *j != joint)
            {
                return Err(format!(
                    "joint_map maps {joint} and {} both to {name:?}",
                    other.0
                ));
            }
        }
        Ok(())
    }

    /// A message's swing, boom, arm and bucket angles (other joints ignored, any order).
    pub fn pick(&self, names: &[String], positions_rad: &[f64]) -> Result<[f64; 4], MissingJoints> {
        let mut out = [0.0; 4];
        let mut missing = Vec::new();
        for ((slot, joint), name) in out.iter_mut().zip(JOINT_NAMES).zip(self.names()) {
            match names
                .iter()
                .position(|n| n == name)
                .and_then(|k| positions_rad.get(k))
            {
                Some(&q) if q.is_finite() => *slot = q,
                _ => missing.push((joint, name.to_string())),
            }
        }
        match missing.is_empty() {
            true => Ok(out),
            false => Err(MissingJoints {
                missing,
                present: names.to_vec(),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn strings(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn a_driver_s_names_in_its_own_order_with_an_extra_joint_map_to_the_chain() {
        let map = JointMap {
            swing: "ex1_swing_joint".into(),
            boom: "ex1_boom_joint".into(),
            arm: "ex1_arm_joint".into(),
            bucket: "ex1_bucket_joint".into(),
        };
        assert_eq!(map.validate(), Ok(()));
        let names = strings(&[
            "ex1_bucket_joint",
            "ex1_thumb_joint",
            "ex1_arm_joint",
            "ex1_swing_joint",
            "ex1_boom_joint",
        ]);
        assert_eq!(
            map.pick(&names, &[0.4, 9.0, -1.2, 0.1, 0.7]),
            Ok([0.1, 0.7, -1.2, 0.4])
        );
    }

    #[test]
    fn unmapped_names_are_an_error_naming_each_missing_joint() {
        let names = strings(&["ex1_swing_joint", "ex1_boom_joint", "arm", "bucket"]);
        let e = JointMap::default()
            .pick(&names, &[0.0, 0.1, 0.2, 0.3])
            .expect_err("swing and boom are not there");
        assert_eq!(
            e.missing,
            [("swing", "swing".to_string()), ("boom", "boom".to_string())]
        );
        let text = e.to_string();
        assert!(
            text.contains("swing (\"swing\")") && text.contains("ex1_boom_joint"),
            "{text}"
        );
        // A NaN reading is no reading; a short position list is a missing joint.
        let names = strings(&["swing", "boom", "arm", "bucket"]);
        assert!(JointMap::default()
            .pick(&names, &[0.0, f64::NAN, 0.2])
            .is_err_and(|e| e.missing.len() == 2));
    }

    #[test]
    fn a_map_with_an_empty_or_a_shared_name_is_refused() {
        let mut map = JointMap {
            arm: "boom".into(),
            ..JointMap::default()
        };
        assert!(map
            .validate()
            .is_err_and(|e| e.contains("boom and arm both to \"boom\"")));
        map.arm = " ".into();
        assert!(map.validate().is_err_and(|e| e.contains("joint_map.arm")));
    }
}
