//! A serial chain of revolute and prismatic joints and its rigid-body algorithms:
//! recursive Newton-Euler (inverse dynamics, bias forces, gravity), the composite
//! rigid-body algorithm (mass matrix), the articulated-body algorithm and a Cholesky solve
//! (forward dynamics), and the energies. See docs/DYNAMICS.md for the conventions.
//!
//! Every algorithm works on fixed arrays of [`MAX_DOF`] entries on the stack: nothing
//! allocates, whatever the number of joints. Entries at index `>= dof` of every output
//! are 0.0, and those of every input are ignored.

use crate::spatial::{Articulated, Force, Inertia, Motion, Pose, Vec3};
use nalgebra::SMatrix;

pub use crate::joint::{Joint, JointKind, Limits};
pub use crate::linalg::{cholesky_in_place, cholesky_solve, inertia_tensor, mass_times};

/// The most joints a chain may have: the message contract's.
pub use ipc_types::MAX_DOF;

/// One value per joint; entries at index `>= dof` are unused (0.0 in outputs).
pub type Joints = [f64; MAX_DOF];

/// The joint-space mass matrix; rows and columns `>= dof` are zero.
pub type MassMatrix = SMatrix<f64, MAX_DOF, MAX_DOF>;

/// Per-joint scale factors on a chain's parameters (see [`Robot::scaled`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scales {
    /// Mass of each moved body (centre of mass and rotational inertia about it unchanged).
    pub mass: Joints,
    /// Rotational inertia about each body's centre of mass.
    pub inertia: Joints,
    pub damping: Joints,
    pub friction: Joints,
}

impl Default for Scales {
    fn default() -> Self {
        Scales {
            mass: [1.0; MAX_DOF],
            inertia: [1.0; MAX_DOF],
            damping: [1.0; MAX_DOF],
            friction: [1.0; MAX_DOF],
        }
    }
}

/// Standard gravity along -z of the base frame (m/s^2).
pub const STANDARD_GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];

/// Default velocity below which Coulomb friction is smoothed (`tanh(dq / v)`), rad/s.
pub const DEFAULT_FRICTION_VELOCITY: f64 = 0.05;

/// A serial chain of at most [`MAX_DOF`] moving joints on a fixed base.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    name: String,
    dof: usize,
    joints: [Joint; MAX_DOF],
    joint_names: Vec<String>,
    link_names: Vec<String>,
    /// Gravity acceleration in the base frame.
    gravity: Vec3,
    friction_velocity: f64,
}

/// A chain that cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ChainError {
    #[error("{0} moving joints: at most {MAX_DOF} are supported")]
    TooManyJoints(usize),
    #[error("no moving joint (revolute, continuous or prismatic)")]
    NoJoints,
}

impl Robot {
    /// A chain from its joints in order from the base, each with its name and the name
    /// of the body it moves. Gravity is [`STANDARD_GRAVITY`].
    pub fn new(
        name: impl Into<String>,
        joints: Vec<(String, String, Joint)>,
    ) -> Result<Robot, ChainError> {
        if joints.is_empty() {
            return Err(ChainError::NoJoints);
        }
        if joints.len() > MAX_DOF {
            return Err(ChainError::TooManyJoints(joints.len()));
        }
        let mut robot = Robot {
            name: name.into(),
            dof: joints.len(),
            joints: [Joint::FIXED_ZERO; MAX_DOF],
            joint_names: Vec::with_capacity(joints.len()),
            link_names: Vec::with_capacity(joints.len()),
            gravity: Vec3::from(STANDARD_GRAVITY),
            friction_velocity: DEFAULT_FRICTION_VELOCITY,
        };
        for (i, (joint_name, link_name, joint)) in joints.into_iter().enumerate() {
            robot.joints[i] = joint;
            robot.joint_names.push(joint_name);
            robot.link_names.push(link_name);
        }
        Ok(robot)
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn dof(&self) -> usize {
        self.dof
    }

    /// The moving joints, from the base outwards.
    pub fn joints(&self) -> &[Joint] {
        &self.joints[..self.dof]
    }

    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// The URDF child link of each moving joint (the body it moves).
    pub fn link_names(&self) -> &[String] {
        &self.link_names
    }

    pub fn gravity(&self) -> [f64; 3] {
        [self.gravity.x, self.gravity.y, self.gravity.z]
    }

    pub fn set_gravity(&mut self, g: [f64; 3]) {
        self.gravity = Vec3::from(g);
    }

    pub fn friction_velocity(&self) -> f64 {
        self.friction_velocity
    }

    /// Velocity scale of the Coulomb friction's smoothing (must be positive).
    pub fn set_friction_velocity(&mut self, v: f64) {
        self.friction_velocity = v;
    }

    /// The same chain with each body's mass and rotational inertia, and each joint's
    /// damping and friction, multiplied by the factors of its joint. A mass factor keeps
    /// the centre of mass and the rotational inertia about it: the body gets heavier, not
    /// bigger (use both factors to scale a body's density).
    pub fn scaled(&self, s: &Scales) -> Robot {
        let mut out = self.clone();
        for (i, j) in out.joints[..self.dof].iter_mut().enumerate() {
            let (m, c, ic) = (j.body.mass, j.body.com(), j.body.inertia_about_com());
            j.body = Inertia::from_com(m * s.mass[i], c, ic * s.inertia[i]);
            j.damping *= s.damping[i];
            j.friction *= s.friction[i];
        }
        out
    }

    /// Each joint's frame pose at `q` in its parent's.
    #[inline]
    fn poses(&self, q: &Joints) -> [Pose; MAX_DOF] {
        let mut poses = [Pose::IDENTITY; MAX_DOF];
        for i in 0..self.dof {
            poses[i] = self.joints[i].pose(q[i]);
        }
        poses
    }

    /// Base acceleration that stands for gravity: `(0, -g)`.
    #[inline]
    fn base_acceleration(&self) -> Motion {
        Motion::new(Vec3::zeros(), -self.gravity)
    }

    /// Inverse dynamics (recursive Newton-Euler): the joint torques
    /// `M(q) qdd + C(q, dq) dq + g(q)` of the rigid bodies (joint friction excluded).
    pub fn inverse_dynamics(&self, q: &Joints, dq: &Joints, qdd: &Joints) -> Joints {
        self.rnea(q, dq, qdd, true)
    }

    /// Bias forces `h(q, dq) = C(q, dq) dq + g(q)` (inverse dynamics at `qdd = 0`).
    pub fn bias(&self, q: &Joints, dq: &Joints) -> Joints {
        self.rnea(q, dq, &[0.0; MAX_DOF], true)
    }

    /// Gravity torques `g(q)`: what holds the chain still at `q`.
    pub fn gravity_torques(&self, q: &Joints) -> Joints {
        self.rnea(q, &[0.0; MAX_DOF], &[0.0; MAX_DOF], true)
    }

    #[inline]
    fn rnea(&self, q: &Joints, dq: &Joints, qdd: &Joints, with_gravity: bool) -> Joints {
        let n = self.dof;
        let poses = self.poses(q);
        let mut f = [Force::ZERO; MAX_DOF];
        let mut v = Motion::ZERO;
        let mut a = if with_gravity {
            self.base_acceleration()
        } else {
            Motion::ZERO
        };
        for i in 0..n {
            let joint = &self.joints[i];
            let s = joint.subspace();
            let vj = s.scaled(dq[i]);
            v = poses[i].motion_to_child(&v) + vj;
            a = poses[i].motion_to_child(&a) + s.scaled(qdd[i]) + v.cross_motion(&vj);
            let momentum = joint.body.mul(&v);
            f[i] = joint.body.mul(&a) + v.cross_force(&momentum);
        }
        let mut tau = [0.0; MAX_DOF];
        for i in (0..n).rev() {
            tau[i] = self.joints[i].subspace().dot(&f[i]);
            if i > 0 {
                let to_parent = poses[i].force_to_parent(&f[i]);
                f[i - 1] += to_parent;
            }
        }
        tau
    }

    /// The mass matrix `M(q)` (composite rigid-body algorithm); symmetric, positive
    /// definite for physical inertias, zero outside `dof x dof`.
    pub fn mass_matrix(&self, q: &Joints) -> MassMatrix {
        let n = self.dof;
        let poses = self.poses(q);
        let mut composite = [Inertia::ZERO; MAX_DOF];
        for (c, j) in composite.iter_mut().zip(&self.joints[..n]) {
            *c = j.body;
        }
        for i in (1..n).rev() {
            let moved = composite[i].to_parent(&poses[i]);
            composite[i - 1] = composite[i - 1] + moved;
        }
        let mut m = MassMatrix::zeros();
        for i in 0..n {
            let s = self.joints[i].subspace();
            let mut f = composite[i].mul(&s);
            m[(i, i)] = s.dot(&f);
            for j in (0..i).rev() {
                f = poses[j + 1].force_to_parent(&f);
                let mij = self.joints[j].subspace().dot(&f);
                m[(i, j)] = mij;
                m[(j, i)] = mij;
            }
        }
        m
    }

    /// Joint friction torques (they act as `-friction(dq)`): `damping dq +
    /// friction tanh(dq / friction_velocity)` per joint.
    #[inline]
    pub fn joint_friction(&self, dq: &Joints) -> Joints {
        let mut out = [0.0; MAX_DOF];
        for i in 0..self.dof {
            let j = &self.joints[i];
            out[i] = j.damping * dq[i];
            if j.friction != 0.0 {
                out[i] += j.friction * (dq[i] / self.friction_velocity).tanh();
            }
        }
        out
    }

    /// Forward dynamics: `qdd` with `M(q) qdd = tau - h(q, dq) - friction(dq)` for the
    /// applied joint torques `tau` (actuator plus external). Uses the method measured
    /// faster on both shipped arms, the articulated-body algorithm (docs/DYNAMICS.md has
    /// the figures; `hil model --bench` re-measures them).
    #[inline]
    pub fn forward_dynamics(&self, q: &Joints, dq: &Joints, tau: &Joints) -> Joints {
        self.forward_dynamics_aba(q, dq, tau)
    }

    /// Forward dynamics through the mass matrix: CRBA, RNEA for `h` and a Cholesky solve.
    pub fn forward_dynamics_crba(&self, q: &Joints, dq: &Joints, tau: &Joints) -> Joints {
        let h = self.bias(q, dq);
        let fr = self.joint_friction(dq);
        let mut rhs = [0.0; MAX_DOF];
        for i in 0..self.dof {
            rhs[i] = tau[i] - h[i] - fr[i];
        }
        let mut m = self.mass_matrix(q);
        cholesky_in_place(&mut m, self.dof);
        cholesky_solve(&m, self.dof, &mut rhs);
        rhs
    }

    /// Forward dynamics with the articulated-body algorithm (Featherstone), O(n).
    pub fn forward_dynamics_aba(&self, q: &Joints, dq: &Joints, tau: &Joints) -> Joints {
        let n = self.dof;
        let poses = self.poses(q);
        let fr = self.joint_friction(dq);
        let mut ia = [Articulated::from_rigid(&Inertia::ZERO); MAX_DOF];
        let mut pa = [Force::ZERO; MAX_DOF];
        let mut c = [Motion::ZERO; MAX_DOF];
        let mut v = Motion::ZERO;
        for i in 0..n {
            let joint = &self.joints[i];
            let vj = joint.subspace().scaled(dq[i]);
            v = poses[i].motion_to_child(&v) + vj;
            c[i] = v.cross_motion(&vj);
            ia[i] = Articulated::from_rigid(&joint.body);
            let momentum = joint.body.mul(&v);
            pa[i] = v.cross_force(&momentum);
        }
        let mut u_col = [Force::ZERO; MAX_DOF];
        let mut inv_d = [0.0; MAX_DOF];
        let mut u = [0.0; MAX_DOF];
        for i in (0..n).rev() {
            let s = self.joints[i].subspace();
            u_col[i] = ia[i].mul(&s);
            inv_d[i] = 1.0 / s.dot(&u_col[i]);
            u[i] = tau[i] - fr[i] - s.dot(&pa[i]);
            if i > 0 {
                let reduced = ia[i].minus_outer(&u_col[i], inv_d[i]);
                let p = pa[i] + reduced.mul(&c[i]) + u_col[i].scaled(u[i] * inv_d[i]);
                let moved = reduced.to_parent(&poses[i]);
                ia[i - 1] += moved;
                pa[i - 1] += poses[i].force_to_parent(&p);
            }
        }
        let mut qdd = [0.0; MAX_DOF];
        let mut a = self.base_acceleration();
        for i in 0..n {
            let s = self.joints[i].subspace();
            let a_prime = poses[i].motion_to_child(&a) + c[i];
            qdd[i] = (u[i] - a_prime.dot(&u_col[i])) * inv_d[i];
            a = a_prime + s.scaled(qdd[i]);
        }
        qdd
    }

    /// Kinetic energy `1/2 sum_i v_i . I_i v_i` from the bodies' spatial velocities (an
    /// independent route to `1/2 dq^T M dq`).
    pub fn kinetic_energy(&self, q: &Joints, dq: &Joints) -> f64 {
        let poses = self.poses(q);
        let mut v = Motion::ZERO;
        let mut t = 0.0;
        for i in 0..self.dof {
            let joint = &self.joints[i];
            v = poses[i].motion_to_child(&v) + joint.subspace().scaled(dq[i]);
            t += 0.5 * v.dot(&joint.body.mul(&v));
        }
        t
    }

    /// Gravitational potential energy `-sum_i m_i g . p_i` (`p_i` the centre of mass of
    /// body `i` in the base frame); its gradient is [`Robot::gravity_torques`].
    pub fn potential_energy(&self, q: &Joints) -> f64 {
        let poses = self.poses(q);
        let mut world = Pose::IDENTITY;
        let mut v = 0.0;
        for (pose, joint) in poses.iter().zip(&self.joints[..self.dof]) {
            world = world.then(pose);
            let body = &joint.body;
            // m p = rot h + m pos
            let first_moment = world.rot * body.h + world.pos * body.mass;
            v -= self.gravity.dot(&first_moment);
        }
        v
    }

    /// Kinetic plus potential energy.
    pub fn energy(&self, q: &Joints, dq: &Joints) -> f64 {
        self.kinetic_energy(q, dq) + self.potential_energy(q)
    }

    /// The pose of every body frame in the base frame (forward kinematics).
    pub fn body_poses(&self, q: &Joints) -> [Pose; MAX_DOF] {
        let poses = self.poses(q);
        let mut world = Pose::IDENTITY;
        let mut out = [Pose::IDENTITY; MAX_DOF];
        for i in 0..self.dof {
            world = world.then(&poses[i]);
            out[i] = world;
        }
        out
    }

    /// Cholesky factor check of `M(q)`: the first joint whose pivot is not positive
    /// (relative to the largest diagonal entry), if any.
    pub fn singular_joint(&self, q: &Joints) -> Option<usize> {
        let mut m = self.mass_matrix(q);
        let scale = (0..self.dof).map(|i| m[(i, i)]).fold(0.0, f64::max);
        let n = self.dof;
        for j in 0..n {
            let mut d = m[(j, j)];
            for k in 0..j {
                d -= m[(j, k)] * m[(j, k)];
            }
            if d.is_nan() || d <= 1e-12 * scale || !d.is_finite() {
                return Some(j);
            }
            let l = d.sqrt();
            m[(j, j)] = l;
            for i in j + 1..n {
                let mut s = m[(i, j)];
                for k in 0..j {
                    s -= m[(i, k)] * m[(j, k)];
                }
                m[(i, j)] = s / l;
            }
        }
        None
    }
}
