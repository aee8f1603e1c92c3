//! Rigid frames as IFC places things: `IfcAxis2Placement3D` and `IfcAxis2Placement2D` built by
//! the standard's rules, composed along `IfcLocalPlacement` chains.

/// A right-handed orthonormal frame in its parent's coordinates: `parent = x·u + y·v + z·w +
/// origin` for a point `(u, v, w)` of the frame. Translations are in the file's length unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Frame {
    /// The frame's x axis in the parent (unit length).
    pub x: [f64; 3],
    /// The frame's y axis in the parent (unit length).
    pub y: [f64; 3],
    /// The frame's z axis in the parent (unit length).
    pub z: [f64; 3],
    /// The frame's origin in the parent.
    pub origin: [f64; 3],
}

/// Below this length a direction is taken as zero (IFC directions need not be unit vectors).
const MIN_LENGTH: f64 = 1e-12;

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `v` scaled to unit length, `None` when it is (nearly) zero or not finite.
pub(crate) fn normalise(v: [f64; 3]) -> Option<[f64; 3]> {
    let n = dot(v, v).sqrt();
    match n.is_finite() && n > MIN_LENGTH {
        true if n == 1.0 => Some(v),
        true => Some(v.map(|c| c / n)),
        false => None,
    }
}

impl Frame {
    /// The parent's own axes at its origin.
    pub const IDENTITY: Frame = Frame {
        x: [1.0, 0.0, 0.0],
        y: [0.0, 1.0, 0.0],
        z: [0.0, 0.0, 1.0],
        origin: [0.0; 3],
    };

    /// An `IfcAxis2Placement3D(Location, Axis, RefDirection)`: z is `Axis` (default +Z), x is
    /// `RefDirection` (default +X, or +Z when the axis is along X) made orthogonal to z, and
    /// y = z × x. `None` when an axis is zero or `RefDirection` is parallel to `Axis`.
    pub fn axis2_3d(
        location: [f64; 3],
        axis: Option<[f64; 3]>,
        ref_direction: Option<[f64; 3]>,
    ) -> Option<Frame> {
        let z = normalise(axis.unwrap_or([0.0, 0.0, 1.0]))?;
        let default_x = match normalise(cross(z, [1.0, 0.0, 0.0])) {
            Some(_) => [1.0, 0.0, 0.0],
            None => [0.0, 0.0, 1.0],
        };
        let r = ref_direction.unwrap_or(default_x);
        let along = dot(r, z);
        let x = normalise([0, 1, 2].map(|k| r[k] - along * z[k]))?;
        Some(Frame {
            x,
            y: cross(z, x),
            z,
            origin: location,
        })
    }

    /// An `IfcAxis2Placement2D(Location, RefDirection)` as a frame in the parent's xy plane:
    /// x is `RefDirection` (default +X), y its left normal, z = +Z.
    pub fn axis2_2d(location: [f64; 2], ref_direction: Option<[f64; 2]>) -> Option<Frame> {
        let [a, b] = ref_direction.unwrap_or([1.0, 0.0]);
        let x = normalise([a, b, 0.0])?;
        Some(Frame {
            x,
            y: [-x[1], x[0], 0.0],
            z: [0.0, 0.0, 1.0],
            origin: [location[0], location[1], 0.0],
        })
    }

    /// A direction of this frame in the parent.
    pub fn direction(&self, d: [f64; 3]) -> [f64; 3] {
        [0, 1, 2].map(|k| self.x[k] * d[0] + self.y[k] * d[1] + self.z[k] * d[2])
    }

    /// A point of this frame in the parent.
    pub fn point(&self, p: [f64; 3]) -> [f64; 3] {
        let d = self.direction(p);
        [0, 1, 2].map(|k| d[k] + self.origin[k])
    }

    /// `child` (given in this frame) in this frame's parent: `parent_from_child =
    /// parent_from_self · self_from_child`.
    pub fn compose(&self, child: &Frame) -> Frame {
        Frame {
            x: self.direction(child.x),
            y: self.direction(child.y),
            z: self.direction(child.z),
            origin: self.point(child.origin),
        }
    }
}

/// The heading of a horizontal direction about +Z, `atan2(y, x)` in (−π, π].
pub(crate) fn yaw_rad(direction: [f64; 3]) -> f64 {
    let yaw = direction[1].atan2(direction[0]);
    match yaw == -std::f64::consts::PI {
        true => std::f64::consts::PI,
        false => yaw,
    }
}

/// The angle between `direction` and the vertical line (up or down), radians.
pub(crate) fn tilt_rad(direction: [f64; 3]) -> f64 {
    let h = direction[0].hypot(direction[1]);
    h.atan2(direction[2].abs())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        (0..3).all(|k| (a[k] - b[k]).abs() < 1e-12)
    }

    #[test]
    fn axis2_placement_defaults_and_projection() {
        let f = Frame::axis2_3d([1.0, 2.0, 3.0], None, None).expect("frame");
        assert_eq!(
            (f.x, f.y, f.z),
            (Frame::IDENTITY.x, Frame::IDENTITY.y, Frame::IDENTITY.z)
        );
        // RefDirection not orthogonal to Axis: projected, then normalised.
        let f =
            Frame::axis2_3d([0.0; 3], Some([0.0, 0.0, 2.0]), Some([3.0, 3.0, 5.0])).expect("frame");
        let s = 0.5_f64.sqrt();
        assert!(close(f.x, [s, s, 0.0]) && close(f.y, [-s, s, 0.0]), "{f:?}");
        // Axis along X: the default RefDirection is +Z.
        let f = Frame::axis2_3d([0.0; 3], Some([1.0, 0.0, 0.0]), None).expect("frame");
        assert!(
            close(f.x, [0.0, 0.0, 1.0]) && close(f.y, [0.0, -1.0, 0.0]),
            "{f:?}"
        );
        assert_eq!(Frame::axis2_3d([0.0; 3], Some([0.0; 3]), None), None);
        assert_eq!(Frame::axis2_3d([0.0; 3], None, Some([0.0, 0.0, 1.0])), None);
    }

    #[test]
    fn composition_applies_the_parent_rotation() {
        let parent = Frame::axis2_3d([10.0, 0.0, 0.0], None, Some([0.0, 1.0, 0.0])).expect("f");
        let child = Frame::axis2_2d([2.0, 0.0], Some([0.0, -1.0])).expect("f");
        let c = parent.compose(&child);
        assert!(close(c.origin, [10.0, 2.0, 0.0]), "{c:?}");
        assert!(close(c.x, [1.0, 0.0, 0.0]), "{c:?}");
        assert_eq!(yaw_rad(parent.x), FRAC_PI_2);
        assert_eq!(yaw_rad([-1.0, -0.0, 0.0]), std::f64::consts::PI);
        assert!((tilt_rad([0.0, 1.0, -1.0]) - FRAC_PI_2 / 2.0).abs() < 1e-15);
    }
}
