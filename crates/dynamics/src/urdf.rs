//! URDF -> [`Robot`]: parsed with `urdf-rs`, then checked and reduced to a serial chain.
//!
//! The root link (the one that is no joint's child) is fixed to the world, and gravity is
//! given in its frame. Fixed joints are folded away: a link fixed to a moving body adds
//! its inertia to that body, links fixed to the root do not move, and fixed joints between
//! moving ones compose into the next joint's origin. What the chain cannot express is an
//! error naming the element: floating, planar and spherical joints, `<mimic>`, a link
//! with two parents (a closed loop), several roots, a link whose subtree branches into two
//! moving chains, more than [`MAX_DOF`] moving joints, and a moving body with no inertia at
//! all. Suspicious data (an inertia tensor that is not positive definite or violates the
//! triangle inequality, a moved link without mass) is a [`UrdfWarning`].

use crate::robot::{Joint, JointKind, Limits, MAX_DOF, Robot, inertia_tensor};
use crate::spatial::{Inertia, Mat3, Pose, Vec3};
use nalgebra::SymmetricEigen;
use std::collections::HashMap;
use std::path::Path;

/// A URDF that does not give a supported chain; `Display` is one line naming the element.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct UrdfError(pub String);

/// Data that loads but is likely wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfWarning {
    /// The element, e.g. "link `panda_link3`".
    pub element: String,
    pub message: String,
}

impl std::fmt::Display for UrdfWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.element, self.message)
    }
}

/// A loaded chain and what looked suspicious in it.
#[derive(Debug, Clone, PartialEq)]
pub struct Loaded {
    pub robot: Robot,
    pub warnings: Vec<UrdfWarning>,
}

fn err<T>(message: impl Into<String>) -> Result<T, UrdfError> {
    Err(UrdfError(message.into()))
}

/// Reads and loads a URDF file.
pub fn load_file(path: impl AsRef<Path>) -> Result<Loaded, UrdfError> {
    let path = path.as_ref();
    let size = std::fs::metadata(path).map_or(0, |m| m.len());
    if size > crate::xml_depth::MAX_BYTES as u64 {
        return err(format!(
            "{} is {size} bytes: a URDF of at most {} is accepted",
            path.display(),
            crate::xml_depth::MAX_BYTES
        ));
    }
    let text = std::fs::read_to_string(path)
        .map_err(|e| UrdfError(format!("cannot read {}: {e}", path.display())))?;
    load_str(&text)
}

/// Loads URDF text.
pub fn load_str(text: &str) -> Result<Loaded, UrdfError> {
    crate::xml_depth::check(text).map_err(UrdfError)?;
    let parsed = urdf_rs::read_from_string(text).map_err(|e| {
        let message = e.to_string();
        UrdfError(format!(
            "invalid URDF: {}",
            message.lines().next().unwrap_or("unreadable").trim()
        ))
    })?;
    Builder::new(&parsed)?.build()
}

fn finite3(what: &str, v: &[f64; 3]) -> Result<(), UrdfError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        err(format!("{what} must be finite, got {v:?}"))
    }
}

fn pose_of(what: &str, origin: &urdf_rs::Pose) -> Result<Pose, UrdfError> {
    finite3(&format!("{what} <origin xyz>"), &origin.xyz)?;
    finite3(&format!("{what} <origin rpy>"), &origin.rpy)?;
    Ok(Pose::from_xyz_rpy(*origin.xyz, *origin.rpy))
}

/// One moving body as it is merged: the inertia of its links in its frame, and their names.
#[derive(Debug, Default)]
struct Body {
    inertia: Inertia,
    links: Vec<String>,
}

struct Builder<'a> {
    urdf: &'a urdf_rs::Robot,
    /// Link name -> index into `urdf.links`.
    link_index: HashMap<&'a str, usize>,
    /// Per link: the joints (indices) whose parent it is, in document order.
    children: Vec<Vec<usize>>,
    /// Per link: whether a moving joint lies below it.
    moving_below: Vec<bool>,
    root: usize,
    warnings: Vec<UrdfWarning>,
}

fn is_moving(j: &urdf_rs::Joint) -> bool {
    !matches!(j.joint_type, urdf_rs::JointType::Fixed)
}

impl<'a> Builder<'a> {
    fn new(urdf: &'a urdf_rs::Robot) -> Result<Builder<'a>, UrdfError> {
        if urdf.links.is_empty() {
            return err("the URDF has no <link>");
        }
        let mut link_index = HashMap::new();
        for (i, l) in urdf.links.iter().enumerate() {
            if link_index.insert(l.name.as_str(), i).is_some() {
                return err(format!("link `{}` is defined twice", l.name));
            }
        }
        let mut joint_names = HashMap::new();
        let mut parent_joint: Vec<Option<usize>> = vec![None; urdf.links.len()];
        let mut children = vec![Vec::new(); urdf.links.len()];
        for (k, j) in urdf.joints.iter().enumerate() {
            if joint_names.insert(j.name.as_str(), k).is_some() {
                return err(format!("joint `{}` is defined twice", j.name));
            }
            match j.joint_type {
                urdf_rs::JointType::Floating => {
                    return err(format!(
                        "joint `{}`: floating joints (a floating base) are not supported: the root link is fixed to the world",
                        j.name
                    ));
                }
                urdf_rs::JointType::Planar | urdf_rs::JointType::Spherical => {
                    return err(format!(
                        "joint `{}`: type `{}` is not supported (only revolute, continuous, prismatic and fixed)",
                        j.name,
                        format!("{:?}", j.joint_type).to_lowercase()
                    ));
                }
                _ => {}
            }
            if j.mimic.is_some() {
                return err(format!(
                    "joint `{}`: <mimic> joints are not supported (every moving joint is actuated on its own)",
                    j.name
                ));
            }
            let Some(&parent) = link_index.get(j.parent.link.as_str()) else {
                return err(format!(
                    "joint `{}`: parent link `{}` is not defined",
                    j.name, j.parent.link
                ));
            };
            let Some(&child) = link_index.get(j.child.link.as_str()) else {
                return err(format!(
                    "joint `{}`: child link `{}` is not defined",
                    j.name, j.child.link
                ));
            };
            if let Some(other) = parent_joint[child] {
                return err(format!(
                    "link `{}` is the child of joints `{}` and `{}`: closed kinematic chains are not supported",
                    j.child.link, urdf.joints[other].name, j.name
                ));
            }
            parent_joint[child] = Some(k);
            children[parent].push(k);
        }
        let roots: Vec<usize> = (0..urdf.links.len())
            .filter(|&l| parent_joint[l].is_none())
            .collect();
        let root = match roots.as_slice() {
            [] => {
                return err(
                    "no root link (every link is a joint's child): the joints form a closed chain",
                );
            }
            [root] => *root,
            [a, b, ..] => {
                return err(format!(
                    "links `{}` and `{}` are both roots (no joint's child): the URDF is not one connected tree",
                    urdf.links[*a].name, urdf.links[*b].name
                ));
            }
        };
        let mut b = Builder {
            urdf,
            link_index,
            children,
            moving_below: vec![false; urdf.links.len()],
            root,
            warnings: Vec::new(),
        };
        // Links not reachable from the one root sit on a cycle.
        let mut reached = vec![false; urdf.links.len()];
        b.mark(root, &mut reached);
        if let Some(l) = reached.iter().position(|r| !r) {
            return err(format!(
                "link `{}` is not connected to the root `{}`: its joints form a closed chain",
                urdf.links[l].name, urdf.links[root].name
            ));
        }
        Ok(b)
    }

    /// Depth-first from `link`: marks reached links and computes `moving_below`.
    fn mark(&mut self, link: usize, reached: &mut [bool]) -> bool {
        reached[link] = true;
        let mut moving = false;
        for k in self.children[link].clone() {
            let j = &self.urdf.joints[k];
            let child = self.link_index[j.child.link.as_str()];
            let below = self.mark(child, reached);
            moving |= below || is_moving(j);
        }
        self.moving_below[link] = moving;
        moving
    }

    fn warn(&mut self, element: String, message: String) {
        self.warnings.push(UrdfWarning { element, message });
    }

    /// The inertia of one link in its own frame, with the link's own checks.
    fn link_inertia(&mut self, link: usize) -> Result<Inertia, UrdfError> {
        let l = &self.urdf.links[link];
        let what = format!("link `{}`", l.name);
        let inertial = &l.inertial;
        let mass = inertial.mass.value;
        let i = &inertial.inertia;
        let values = [i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz];
        if !mass.is_finite() || values.iter().any(|v| !v.is_finite()) {
            return err(format!("{what}: <inertial> values must be finite"));
        }
        if mass < 0.0 {
            return err(format!("{what}: negative mass {mass}"));
        }
        let origin = pose_of(&format!("{what} <inertial>"), &inertial.origin)?;
        let tensor = inertia_tensor(i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz);
        if values.iter().any(|&v| v != 0.0) {
            if mass == 0.0 {
                self.warn(
                    what.clone(),
                    "zero mass with a non-zero inertia tensor".into(),
                );
            }
            self.check_tensor(&what, &tensor);
        }
        // The inertia frame's orientation: I_link = R I R^T about the centre of mass.
        let ic = origin.rot * tensor * origin.rot.transpose();
        Ok(Inertia::from_com(mass, origin.pos, ic))
    }

    fn check_tensor(&mut self, what: &str, tensor: &Mat3) {
        let eig = SymmetricEigen::new(*tensor).eigenvalues;
        let mut p = [eig[0], eig[1], eig[2]];
        p.sort_by(f64::total_cmp);
        let scale = p[2].abs().max(f64::MIN_POSITIVE);
        if p[0] <= 1e-12 * scale {
            self.warn(
                what.to_string(),
                format!(
                    "inertia tensor is not positive definite (principal moments {:.6e}, {:.6e}, {:.6e})",
                    p[0], p[1], p[2]
                ),
            );
        } else if p[0] + p[1] < p[2] * (1.0 - 1e-9) {
            self.warn(
                what.to_string(),
                format!(
                    "principal moments {:.6e}, {:.6e}, {:.6e} violate the triangle inequality (no rigid body has them)",
                    p[0], p[1], p[2]
                ),
            );
        }
    }

    /// Adds `link`'s own inertia to `body`, `pose` being `link`'s frame in the body frame.
    fn merge_link(&mut self, link: usize, pose: Pose, body: &mut Body) -> Result<(), UrdfError> {
        body.inertia = body.inertia + self.link_inertia(link)?.to_parent(&pose);
        body.links.push(self.urdf.links[link].name.clone());
        Ok(())
    }

    /// Adds to `body` every link hanging through `joints` from the link at `pose` (the
    /// whole subtree below them must be fixed).
    fn merge_fixed(
        &mut self,
        joints: &[usize],
        pose: Pose,
        body: &mut Body,
    ) -> Result<(), UrdfError> {
        for &k in joints {
            let j = &self.urdf.joints[k];
            let child = self.link_index[j.child.link.as_str()];
            let child_pose = pose.then(&pose_of(&format!("joint `{}`", j.name), &j.origin)?);
            self.merge_link(child, child_pose, body)?;
            self.merge_fixed(&self.children[child].clone(), child_pose, body)?;
        }
        Ok(())
    }

    fn build(mut self) -> Result<Loaded, UrdfError> {
        // (joint index, accumulated origin, the body it moves)
        let mut chain: Vec<(usize, Pose, Body)> = Vec::new();
        let mut link = self.root;
        // The current link's frame in the current body's frame (the base before the
        // first moving joint).
        let mut pose = Pose::IDENTITY;
        loop {
            let (movers, rigid): (Vec<usize>, Vec<usize>) =
                self.children[link].iter().partition(|&&k| {
                    let j = &self.urdf.joints[k];
                    is_moving(j) || self.moving_below[self.link_index[j.child.link.as_str()]]
                });
            // This link and everything rigidly hanging from it belong to the current body.
            if let Some((_, _, body)) = chain.last_mut() {
                self.merge_link(link, pose, body)?;
                self.merge_fixed(&rigid, pose, body)?;
            }
            match movers.as_slice() {
                [] => break,
                [k] => {
                    let j = &self.urdf.joints[*k];
                    let origin = pose_of(&format!("joint `{}`", j.name), &j.origin)?;
                    let child = self.link_index[j.child.link.as_str()];
                    if is_moving(j) {
                        chain.push((*k, pose.then(&origin), Body::default()));
                        pose = Pose::IDENTITY;
                    } else {
                        pose = pose.then(&origin);
                    }
                    link = child;
                }
                [a, b, ..] => {
                    return err(format!(
                        "link `{}` branches into two moving chains (joints `{}` and `{}`): only serial chains are supported",
                        self.urdf.links[link].name,
                        self.urdf.joints[*a].name,
                        self.urdf.joints[*b].name
                    ));
                }
            }
        }
        if chain.is_empty() {
            return err("no moving joint (revolute, continuous or prismatic)");
        }
        if chain.len() > MAX_DOF {
            return err(format!(
                "{} moving joints: at most {MAX_DOF} are supported",
                chain.len()
            ));
        }
        let mut joints = Vec::with_capacity(chain.len());
        for (k, origin, body) in chain {
            let j = &self.urdf.joints[k];
            joints.push((
                j.name.clone(),
                j.child.link.clone(),
                self.joint(j, origin, body.inertia, &body.links)?,
            ));
        }
        let robot =
            Robot::new(self.urdf.name.clone(), joints).map_err(|e| UrdfError(e.to_string()))?;
        if let Some(i) = robot.singular_joint(&[0.0; MAX_DOF]) {
            return err(format!(
                "joint `{}`: the mass matrix at q = 0 is singular: no inertia moves with this joint (check the <inertial> of link `{}` and the links after it)",
                robot.joint_names()[i],
                robot.link_names()[i]
            ));
        }
        Ok(Loaded {
            robot,
            warnings: self.warnings,
        })
    }

    fn joint(
        &mut self,
        j: &urdf_rs::Joint,
        origin: Pose,
        body: Inertia,
        merged: &[String],
    ) -> Result<Joint, UrdfError> {
        let what = format!("joint `{}`", j.name);
        finite3(&format!("{what} <axis xyz>"), &j.axis.xyz)?;
        let axis = Vec3::from(*j.axis.xyz);
        let norm = axis.norm();
        if norm == 0.0 {
            return err(format!("{what}: <axis xyz> is zero"));
        }
        let axis = axis / norm;
        let kind = match j.joint_type {
            urdf_rs::JointType::Revolute => JointKind::Revolute,
            urdf_rs::JointType::Continuous => JointKind::Continuous,
            urdf_rs::JointType::Prismatic => JointKind::Prismatic,
            _ => unreachable!("only moving joints reach the chain"),
        };
        let (damping, friction) = j
            .dynamics
            .as_ref()
            .map_or((0.0, 0.0), |d| (d.damping, d.friction));
        for (name, v) in [("damping", damping), ("friction", friction)] {
            if !(v.is_finite() && v >= 0.0) {
                return err(format!(
                    "{what}: <dynamics {name}> must be a finite number >= 0, got {v}"
                ));
            }
        }
        let lim = &j.limit;
        let positive_or_none = |v: f64| if v > 0.0 { v } else { f64::INFINITY };
        let (lower, upper) = match kind {
            JointKind::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
            _ if lim.lower < lim.upper => (lim.lower, lim.upper),
            _ => (f64::NEG_INFINITY, f64::INFINITY),
        };
        let limits = Limits {
            lower,
            upper,
            velocity: positive_or_none(lim.velocity),
            effort: positive_or_none(lim.effort),
        };
        let child = &j.child.link;
        if body.mass == 0.0 && body.io == Mat3::zeros() {
            return err(format!(
                "{what} moves link `{child}`, which has no <inertial> (or an all-zero one), and neither does anything fixed to it ({})",
                merged.join(", ")
            ));
        }
        let own_mass = self.urdf.links[self.link_index[child.as_str()]]
            .inertial
            .mass
            .value;
        if body.mass == 0.0 {
            self.warn(
                format!("link `{child}`"),
                format!("the body moved by {what} has zero mass (only rotational inertia)"),
            );
        } else if own_mass == 0.0 {
            self.warn(
                format!("link `{child}`"),
                format!(
                    "moved by {what}, has zero mass (its body's mass comes from the links fixed to it)"
                ),
            );
        }
        Ok(Joint {
            kind,
            axis,
            origin,
            body,
            damping,
            friction,
            limits,
        })
    }
}
