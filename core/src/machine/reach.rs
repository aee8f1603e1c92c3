//! Where a machine's bucket goes: its cutting edge at given joint angles, and the horizontal reach of a
//! digging machine — from any description, not only a DH table.

use super::{MachineDescription, MachineError};
use nalgebra::Point3;

/// Joint angles tried per joint between its limits when the reach is searched.
const REACH_STEPS: usize = 24;

impl MachineDescription {
    /// The bucket's cutting edge in the machine frame at `q_rad`; None when the description states no tip.
    pub fn machine_from_tip_m(&self, q_rad: &[f64]) -> Result<Option<Point3<f64>>, MachineError> {
        let Some((link, at)) = self.tip else {
            return Ok(None);
        };
        let links = self.machine_from_links(q_rad)?;
        Ok(links.get(link).map(|l| l * at))
    }

    /// The digging reach `[nearest, farthest]`, m, horizontal from the first joint's axis (the swing
    /// centre). Farthest: the bucket's cutting edge over the joints' limits (the swing held at 0), among
    /// the poses that put it at or below the ground (z ≤ 0, machine frame), where the bucket can dig.
    /// Nearest: the boom joint's distance from that axis plus 30 % of the boom (to the next joint), where a
    /// folded arm still brings the bucket down without striking the tracks — kinematics alone would fold
    /// the bucket under the machine ([`crate::loading::reach_from_links`]'s rule, for any chain). None
    /// without a tip, with a joint past the swing without finite limits, or when no pose digs.
    pub fn reach_m(&self) -> Option<[f64; 2]> {
        let swing = self.joints.first()?;
        let rest = &self.joints[1..];
        if rest
            .iter()
            .any(|j| !(j.limits_rad.0.is_finite() && j.limits_rad.1.is_finite()))
        {
            return None;
        }
        let centre = swing.parent_from_joint.translation.vector;
        let steps = |j: &super::Joint| -> Vec<f64> {
            let (lo, hi) = j.limits_rad;
            (0..=REACH_STEPS)
                .map(|k| lo + (hi - lo) * k as f64 / REACH_STEPS as f64)
                .collect()
        };
        let grids: Vec<Vec<f64>> = rest.iter().map(steps).collect();
        let mut q = vec![0.0; self.joints.len()];
        let mut index = vec![0usize; rest.len()];
        let mut far = f64::NEG_INFINITY;
        'poses: loop {
            for (k, i) in index.iter().enumerate() {
                q[k + 1] = grids[k][*i];
            }
            if let Ok(Some(tip)) = self.machine_from_tip_m(&q) {
                if tip.z <= 0.0 {
                    far = far.max((tip.x - centre.x).hypot(tip.y - centre.y));
                }
            }
            for k in 0..index.len() {
                index[k] += 1;
                if index[k] < grids[k].len() {
                    continue 'poses;
                }
                index[k] = 0;
            }
            break;
        }
        let zero = self
            .machine_from_links(&vec![0.0; self.joints.len()])
            .ok()?;
        let horizontal = |p: &nalgebra::Vector3<f64>| (p.x - centre.x).hypot(p.y - centre.y);
        let boom_joint = zero.get(1)?.translation.vector;
        let boom_m = (zero.get(2)?.translation.vector - boom_joint).norm();
        let near = horizontal(&boom_joint) + 0.3 * boom_m;
        far.is_finite().then_some([near.min(far), far])
    }
}

#[cfg(test)]
mod tests {
    use super::super::ExcavatorModel;

    #[test]
    fn a_dh_chain_s_tip_is_its_last_link_end_and_its_reach_is_within_the_stretched_chain() {
        let model = ExcavatorModel::pc138us();
        let d = model.description();
        let q = [0.3, 0.2, -1.2, -0.6];
        let tip = d
            .machine_from_tip_m(&q)
            .expect("four angles")
            .expect("a tip");
        let want = model.machine_from_links(q)[3].translation.vector;
        assert!((tip.coords - want).norm() < 1e-12, "{tip} vs {want}");
        let [near, far] = d.reach_m().expect("digs");
        let stretched: f64 = model.links.iter().map(|l| l.a_m).sum();
        // The farthest dig at ground level: less than the chain stretched flat (its base is 1.6 m up),
        // more than the boom and arm alone; the nearest the DH rule's.
        assert!(far < stretched && far > 6.9, "far {far} of {stretched}");
        let a_m: Vec<f64> = model.links.iter().map(|l| l.a_m).collect();
        let rule = crate::loading::reach_from_links(&a_m);
        assert!((near - rule[0]).abs() < 1e-9, "near {near} vs {}", rule[0]);
        let mut no_tip = d.clone();
        no_tip.tip = None;
        assert_eq!(no_tip.reach_m(), None);
        assert_eq!(no_tip.machine_from_tip_m(&q), Ok(None));
    }
}
