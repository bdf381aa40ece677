//! One joint of a chain: its kind, axis, frame, moved body, friction and limits, and
//! the motion it makes at a position.

use crate::spatial::{Inertia, Mat3, Motion, Pose, Vec3, axis_angle};

/// How a joint moves its body.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// Rotation about the axis, within position limits.
    Revolute,
    /// Rotation about the axis without position limits.
    Continuous,
    /// Translation along the axis.
    Prismatic,
}

/// Joint limits as the URDF gives them; `f64::INFINITY` (or `-INFINITY`) where it gives none.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub lower: f64,
    pub upper: f64,
    /// Speed limit (rad/s or m/s).
    pub velocity: f64,
    /// Actuator limit (N m or N).
    pub effort: f64,
}

impl Limits {
    pub const NONE: Limits = Limits {
        lower: f64::NEG_INFINITY,
        upper: f64::INFINITY,
        velocity: f64::INFINITY,
        effort: f64::INFINITY,
    };
}

/// One moving joint and the rigid body it moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Joint {
    pub kind: JointKind,
    /// Unit axis in the joint frame (which is also the moved body's frame).
    pub axis: Vec3,
    /// The joint frame at `q = 0` in the previous body's frame (the base for joint 0).
    pub origin: Pose,
    /// The moved body's inertia in its own frame (the URDF child link plus every link
    /// fixed to it).
    pub body: Inertia,
    /// Viscous friction coefficient: torque `-damping dq`.
    pub damping: f64,
    /// Coulomb friction level: torque `-friction tanh(dq / friction_velocity)`.
    pub friction: f64,
    pub limits: Limits,
}

impl Joint {
    pub const FIXED_ZERO: Joint = Joint {
        kind: JointKind::Revolute,
        axis: Vec3::new(0.0, 0.0, 1.0),
        origin: Pose::IDENTITY,
        body: Inertia::ZERO,
        damping: 0.0,
        friction: 0.0,
        limits: Limits::NONE,
    };

    /// The motion subspace `S`: `(axis, 0)` for a rotation, `(0, axis)` for a translation.
    #[inline]
    pub fn subspace(&self) -> Motion {
        match self.kind {
            JointKind::Prismatic => Motion::new(Vec3::zeros(), self.axis),
            _ => Motion::new(self.axis, Vec3::zeros()),
        }
    }

    /// The body frame at joint position `q` in the previous body's frame.
    #[inline]
    pub fn pose(&self, q: f64) -> Pose {
        match self.kind {
            JointKind::Prismatic => Pose {
                rot: self.origin.rot,
                pos: self.origin.pos + self.origin.rot * (self.axis * q),
            },
            _ => Pose {
                rot: rotated(&self.origin.rot, &self.axis, q),
                pos: self.origin.pos,
            },
        }
    }
}

/// `r Rot(a, q)`. URDF axes are nearly always a coordinate axis (every joint of the
/// shipped robots is): about `+-z` (or `x`, `y`) only two columns of `r` mix, 12
/// multiplications instead of Rodrigues' matrix and a full 3x3 product.
#[inline]
fn rotated(r: &Mat3, a: &Vec3, q: f64) -> Mat3 {
    // Columns i, j turn by angle t in their plane: (ci, cj) -> (ci c + cj s, cj c - ci s).
    let turn = |i: usize, j: usize, t: f64| {
        let (s, c) = t.sin_cos();
        let mut out = *r;
        let (ci, cj) = (r.column(i), r.column(j));
        out.set_column(i, &(ci * c + cj * s));
        out.set_column(j, &(cj * c - ci * s));
        out
    };
    match (a.x == 0.0, a.y == 0.0, a.z == 0.0) {
        (true, true, false) => turn(0, 1, q * a.z),
        (false, true, true) => turn(1, 2, q * a.x),
        (true, false, true) => turn(2, 0, q * a.y),
        _ => r * axis_angle(a, q),
    }
}
