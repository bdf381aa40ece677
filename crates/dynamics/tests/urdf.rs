//! URDF loading: what a chain is made of, folding of fixed joints, a prismatic joint
//! against its closed form, and one clear error or warning for every unsupported or
//! suspicious input.

mod common;

use common::*;
use dynamics::urdf::load_str;
use dynamics::{JointKind, MAX_DOF};

/// A link with a diagonal inertia at `com`.
fn link(name: &str, mass: f64, com: [f64; 3], i: [f64; 3]) -> String {
    format!(
        r#"<link name="{name}"><inertial><origin xyz="{} {} {}"/><mass value="{mass}"/>
           <inertia ixx="{}" ixy="0" ixz="0" iyy="{}" iyz="0" izz="{}"/></inertial></link>"#,
        com[0], com[1], com[2], i[0], i[1], i[2]
    )
}

fn joint(name: &str, kind: &str, parent: &str, child: &str, xyz: &str, axis: &str) -> String {
    format!(
        r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>
           <origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/>
           <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>"#
    )
}

fn robot(parts: &[String]) -> String {
    format!("<robot name=\"t\">{}</robot>", parts.concat())
}

fn error_of(text: &str) -> String {
    load_str(text).expect_err("must be rejected").to_string()
}

/// Base + two revolute joints, a body on each.
fn two_joints(extra: &[String]) -> Vec<String> {
    let mut v = vec![
        "<link name=\"base\"/>".to_string(),
        joint("j1", "revolute", "base", "a", "0 0 0.1", "0 0 1"),
        link("a", 1.0, [0.1, 0.0, 0.0], [0.01, 0.02, 0.03]),
        joint("j2", "revolute", "a", "b", "0.3 0 0", "0 1 0"),
        link("b", 2.0, [0.2, 0.0, 0.0], [0.01, 0.02, 0.03]),
    ];
    v.extend_from_slice(extra);
    v
}

#[test]
fn shipped_robots_load_without_warnings() {
    for (name, dof) in [("paper_one_link", 1), ("paper_two_link", 2), ("panda", 7)] {
        let loaded = load(name);
        assert_eq!(loaded.robot.dof(), dof, "{name}");
        assert!(
            loaded.warnings.is_empty(),
            "{name}: {:?}",
            loaded
                .warnings
                .iter()
                .map(|w| w.to_string())
                .collect::<Vec<_>>()
        );
    }
}

#[test]
fn joint_kinds_limits_and_friction_are_read() {
    let text = robot(&[
        "<link name=\"base\"/>".into(),
        r#"<joint name="c" type="continuous"><parent link="base"/><child link="a"/>
           <axis xyz="0 0 2"/><limit effort="5" velocity="3"/>
           <dynamics damping="0.25" friction="0.5"/></joint>"#
            .into(),
        link("a", 1.0, [0.1, 0.0, 0.0], [0.01, 0.02, 0.03]),
        joint("p", "prismatic", "a", "b", "0 0 0", "1 0 0"),
        link("b", 2.0, [0.0, 0.0, 0.0], [0.01, 0.02, 0.03]),
    ]);
    let r = load_str(&text).unwrap().robot;
    let j = r.joints();
    assert_eq!(
        (j[0].kind, j[1].kind),
        (JointKind::Continuous, JointKind::Prismatic)
    );
    // The axis is normalised.
    assert_eq!(j[0].axis, nalgebra::Vector3::new(0.0, 0.0, 1.0));
    assert_eq!((j[0].damping, j[0].friction), (0.25, 0.5));
    assert_eq!(j[0].limits.effort, 5.0);
    assert_eq!(j[0].limits.velocity, 3.0);
    assert!(j[0].limits.lower.is_infinite() && j[0].limits.upper.is_infinite());
    assert_eq!((j[1].limits.lower, j[1].limits.upper), (-3.0, 3.0));
    // Damping and smoothed Coulomb friction oppose the motion.
    let f = r.joint_friction(&joints(&[2.0, 0.0]));
    let expect = 0.25 * 2.0 + 0.5 * (2.0 / r.friction_velocity()).tanh();
    assert!((f[0] - expect).abs() < 1e-15 && f[0] > 0.99 * (0.5 + 0.5));
    assert_eq!(r.joint_friction(&joints(&[-2.0, 0.0]))[0], -f[0]);
}

/// A cart on a prismatic joint along x carrying a pendulum about y (mass `mp` at `l`
/// below the axis, inertia `ip` about its centre of mass):
/// `M = [[mc + mp, -mp l cos t], [-mp l cos t, mp l^2 + ip]]`,
/// `h = [mp l sin t dt^2, mp g l sin t]`.
#[test]
fn cart_pole_matches_its_closed_form() {
    let (mc, mp, l, ip, g) = (2.0, 0.5, 0.7, 0.03, 9.81);
    let text = robot(&[
        "<link name=\"rail\"/>".into(),
        joint("x", "prismatic", "rail", "cart", "0 0 0", "1 0 0"),
        link("cart", mc, [0.05, -0.02, 0.1], [0.1, 0.2, 0.3]),
        joint("theta", "continuous", "cart", "pole", "0 0 0", "0 1 0"),
        link("pole", mp, [0.0, 0.0, -l], [ip, ip, ip]),
    ]);
    let r = load_str(&text).unwrap().robot;
    for (q, dq, _) in lcg_states(2, 50, 7) {
        let (t, dt) = (q[1], dq[1]);
        let m = r.mass_matrix(&q);
        let expect = [
            [mc + mp, -mp * l * t.cos()],
            [-mp * l * t.cos(), mp * l * l + ip],
        ];
        for i in 0..2 {
            for j in 0..2 {
                assert!((m[(i, j)] - expect[i][j]).abs() < 1e-14, "M {m} q {q:?}");
            }
        }
        let h = r.bias(&q, &dq);
        let he = joints(&[mp * l * t.sin() * dt * dt, mp * g * l * t.sin()]);
        assert!(diff(&h, &he) < 1e-13, "h {h:?} vs {he:?}");
        let a = r.forward_dynamics_aba(&q, &dq, &joints(&[1.0, -0.5]));
        let c = r.forward_dynamics_crba(&q, &dq, &joints(&[1.0, -0.5]));
        assert!(diff(&a, &c) < 1e-12);
    }
}

/// A body split over two links joined by a fixed joint has the dynamics of one link with
/// the combined inertia; fixed joints before the first moving joint and between moving
/// joints only move the frames.
#[test]
fn fixed_joints_fold_into_bodies_and_origins() {
    // Split: link b (1 kg at x = 0.1) plus b2 (1 kg at x = 0.2 + 0.1) fixed to it.
    let split = robot(&[
        "<link name=\"world\"/>".into(),
        joint("mount", "fixed", "world", "base", "0 0 0.5", "1 0 0"),
        "<link name=\"base\"/>".into(),
        joint("j1", "revolute", "base", "a", "0 0 0.1", "0 0 1"),
        link("a", 1.0, [0.1, 0.0, 0.0], [0.01, 0.02, 0.03]),
        joint("spacer", "fixed", "a", "a2", "0.1 0 0", "1 0 0"),
        "<link name=\"a2\"/>".into(),
        joint("j2", "revolute", "a2", "b", "0.2 0 0", "0 1 0"),
        link("b", 1.0, [0.1, 0.0, 0.0], [0.0, 0.0, 0.0]),
        joint("weld", "fixed", "b", "b2", "0.2 0 0", "1 0 0"),
        link("b2", 1.0, [0.1, 0.0, 0.0], [0.0, 0.0, 0.0]),
        joint("tool", "fixed", "b2", "tcp", "0.1 0 0", "1 0 0"),
        "<link name=\"tcp\"/>".into(),
    ]);
    // One link: 2 kg at x = 0.2 with the parallel-axis inertia of the two point masses
    // (0.1 m either side): 2 * 1 * 0.1^2 about y and z.
    let merged = robot(&[
        "<link name=\"base\"/>".into(),
        joint("j1", "revolute", "base", "a", "0 0 0.6", "0 0 1"),
        link("a", 1.0, [0.1, 0.0, 0.0], [0.01, 0.02, 0.03]),
        joint("j2", "revolute", "a", "b", "0.3 0 0", "0 1 0"),
        link("b", 2.0, [0.2, 0.0, 0.0], [0.0, 0.02, 0.02]),
    ]);
    let (rs, rm) = (load_str(&split).unwrap(), load_str(&merged).unwrap());
    assert_eq!(rs.robot.dof(), 2);
    assert_eq!(rs.robot.link_names(), ["a", "b"]);
    for (q, dq, u) in lcg_states(2, 20, 3) {
        assert!(mat_max(&(rs.robot.mass_matrix(&q) - rm.robot.mass_matrix(&q))) < 1e-14);
        assert!(diff(&rs.robot.bias(&q, &dq), &rm.robot.bias(&q, &dq)) < 1e-13);
        assert!((rs.robot.potential_energy(&q) - rm.robot.potential_energy(&q)).abs() < 1e-13);
        let _ = u;
    }
    // A massive link rigidly attached to the world (a pedestal) changes nothing.
    let mut pedestal = two_joints(&[]);
    pedestal.push(joint("fix", "fixed", "base", "pedestal", "0 0 -1", "1 0 0"));
    pedestal.push(link("pedestal", 50.0, [0.0, 0.0, 0.0], [1.0, 1.0, 1.0]));
    let (rp, r0) = (
        load_str(&robot(&pedestal)).unwrap().robot,
        load_str(&robot(&two_joints(&[]))).unwrap().robot,
    );
    let q = joints(&[0.4, -0.3]);
    assert_eq!(rp.mass_matrix(&q), r0.mass_matrix(&q));
}

#[test]
fn unsupported_structures_are_one_line_errors_naming_the_element() {
    let cases: Vec<(String, &str)> = vec![
        (
            robot(&two_joints(&[
                joint("j3", "revolute", "a", "c", "0 0 0", "0 0 1"),
                link("c", 1.0, [0.1, 0.0, 0.0], [0.01, 0.01, 0.01]),
            ])),
            "link `a` branches into two moving chains (joints `j2` and `j3`)",
        ),
        (
            robot(&two_joints(&[joint(
                "loop", "fixed", "b", "a", "0 0 0", "1 0 0",
            )])),
            "link `a` is the child of joints `j1` and `loop`: closed kinematic chains",
        ),
        (
            robot(&[
                "<link name=\"base\"/>".into(),
                joint("free", "floating", "base", "a", "0 0 0", "1 0 0"),
                link("a", 1.0, [0.0; 3], [0.1; 3]),
            ]),
            "joint `free`: floating joints (a floating base) are not supported",
        ),
        (
            robot(&[
                "<link name=\"base\"/>".into(),
                joint("slide", "planar", "base", "a", "0 0 0", "0 0 1"),
                link("a", 1.0, [0.0; 3], [0.1; 3]),
            ]),
            "joint `slide`: type `planar` is not supported",
        ),
        (
            robot(&two_joints(&[])).replace(
                "<joint name=\"j2\" type=\"revolute\">",
                "<joint name=\"j2\" type=\"revolute\"><mimic joint=\"j1\"/>",
            ),
            "joint `j2`: <mimic> joints are not supported",
        ),
        (
            robot(&[
                "<link name=\"base\"/>".into(),
                joint("j1", "revolute", "base", "a", "0 0 0", "0 0 1"),
                "<link name=\"a\"/>".into(),
            ]),
            "joint `j1` moves link `a`, which has no <inertial>",
        ),
        (
            robot(&[
                "<link name=\"base\"/>".into(),
                joint("j1", "revolute", "base", "ghost", "0 0 0", "0 0 1"),
            ]),
            "joint `j1`: child link `ghost` is not defined",
        ),
        (
            robot(&["<link name=\"a\"/>".into(), "<link name=\"b\"/>".into()]),
            "links `a` and `b` are both roots",
        ),
        (
            robot(&[
                "<link name=\"base\"/>".into(),
                link("a", 1.0, [0.0; 3], [0.1; 3]),
                link("b", 1.0, [0.0; 3], [0.1; 3]),
                joint("ab", "revolute", "a", "b", "0 0 0", "0 0 1"),
                joint("ba", "revolute", "b", "a", "0 0 0", "0 0 1"),
            ]),
            "is not connected to the root `base`: its joints form a closed chain",
        ),
        (
            robot(&[link("only", 1.0, [0.0; 3], [0.1; 3])]),
            "no moving joint",
        ),
        (
            robot(&two_joints(&[])).replace("<mass value=\"2\"/>", "<mass value=\"-2\"/>"),
            "link `b`: negative mass -2",
        ),
        (
            robot(&two_joints(&[])).replace("<axis xyz=\"0 1 0\"/>", "<axis xyz=\"0 0 0\"/>"),
            "joint `j2`: <axis xyz> is zero",
        ),
        (
            // A point mass on the axis of the last joint: nothing turns with it.
            robot(&[
                "<link name=\"base\"/>".into(),
                joint("j1", "revolute", "base", "a", "0 0 0", "0 0 1"),
                link("a", 1.0, [0.1, 0.0, 0.0], [0.0; 3]),
                joint("j2", "revolute", "a", "b", "0.3 0 0", "1 0 0"),
                link("b", 1.0, [0.2, 0.0, 0.0], [0.0; 3]),
            ]),
            "joint `j2`: the mass matrix at q = 0 is singular",
        ),
        (
            "<robot name=\"x\"><link name=\"a\"></robot>".into(),
            "invalid URDF: ",
        ),
    ];
    for (text, expected) in cases {
        let e = error_of(&text);
        assert!(e.contains(expected), "expected `{expected}` in `{e}`");
        assert!(!e.contains('\n'), "one line: {e}");
    }
    // More than MAX_DOF joints.
    let mut parts = vec!["<link name=\"l0\"/>".to_string()];
    for i in 1..=MAX_DOF + 1 {
        parts.push(joint(
            &format!("j{i}"),
            "revolute",
            &format!("l{}", i - 1),
            &format!("l{i}"),
            "0.1 0 0",
            "0 0 1",
        ));
        parts.push(link(&format!("l{i}"), 1.0, [0.05, 0.0, 0.0], [0.01; 3]));
    }
    assert!(error_of(&robot(&parts)).contains("8 moving joints: at most 7 are supported"));
    // A missing file names it.
    let e = dynamics::urdf::load_file("/nonexistent/arm.urdf")
        .unwrap_err()
        .to_string();
    assert!(e.contains("cannot read /nonexistent/arm.urdf"), "{e}");
}

#[test]
fn deeply_nested_elements_are_refused_before_parsing() {
    // The parser recurses per element: 20 000 levels overflowed the stack (an abort).
    let depth = 20_000;
    let deep = format!(
        "<robot name=\"deep\"><link name=\"base\">{}{}</link></robot>",
        "<visual>".repeat(depth),
        "</visual>".repeat(depth)
    );
    let e = error_of(&deep);
    assert!(e.contains("nests elements more than 100 deep"), "{e}");
    // An ordinary chain is far below the limit.
    assert!(load_str(&robot(&two_joints(&[]))).is_ok());
}

#[test]
fn suspicious_inertial_data_is_a_warning_naming_the_link() {
    let warnings = |text: &str| -> Vec<String> {
        load_str(text)
            .unwrap()
            .warnings
            .iter()
            .map(|w| w.to_string())
            .collect()
    };
    // Not positive definite (a negative principal moment).
    let w = warnings(&robot(&two_joints(&[])).replace("iyy=\"0.02\"", "iyy=\"-0.02\""));
    assert!(
        w.iter()
            .any(|w| w.starts_with("link `a`: inertia tensor is not positive definite")),
        "{w:?}"
    );
    // Positive definite but impossible: 0.01 + 0.02 < 0.1.
    let w = warnings(&robot(&two_joints(&[])).replacen("izz=\"0.03\"", "izz=\"0.1\"", 1));
    assert!(
        w.iter()
            .any(|w| w.starts_with("link `a`: principal moments")
                && w.contains("triangle inequality")),
        "{w:?}"
    );
    // A moved link without mass, its body's mass coming from a fixed child.
    let w = warnings(
        &robot(&two_joints(&[
            joint("weld", "fixed", "b", "c", "0.1 0 0", "1 0 0"),
            link("c", 1.0, [0.0; 3], [0.01; 3]),
        ]))
        .replace("<mass value=\"2\"/>", "<mass value=\"0\"/>"),
    );
    assert!(
        w.iter()
            .any(|w| w.starts_with("link `b`") && w.contains("zero mass")),
        "{w:?}"
    );
    // Zero mass with a non-zero tensor.
    assert!(
        w.iter()
            .any(|w| w == "link `b`: zero mass with a non-zero inertia tensor"),
        "{w:?}"
    );
    // The clean chain has none.
    assert!(warnings(&robot(&two_joints(&[]))).is_empty());
}

/// Axes that are not coordinate axes take the general (Rodrigues) rotation, coordinate
/// axes (of either sign) a faster special case: on a chain with both, the algorithms stay
/// mutually consistent, and turning a joint's axis around (and its angle with it) changes
/// nothing.
#[test]
fn skewed_and_negative_axes_are_consistent() {
    let chain = |a2: &str, a3: &str| {
        robot(&[
            "<link name=\"base\"/>".into(),
            joint("j1", "revolute", "base", "a", "0 0 0.1", "0 0 -1"),
            link("a", 1.0, [0.1, 0.02, 0.0], [0.01, 0.02, 0.03]),
            joint("j2", "revolute", "a", "b", "0.3 0 0", a2),
            link("b", 2.0, [0.2, 0.0, 0.05], [0.02, 0.03, 0.04]),
            joint("j3", "revolute", "b", "c", "0.3 0.1 0", a3),
            link("c", 0.5, [0.1, 0.0, 0.0], [0.01, 0.01, 0.015]),
        ])
    };
    let r = load_str(&chain("0.3 1 -0.5", "1 0 0")).unwrap().robot;
    let flipped = load_str(&chain("-0.3 -1 0.5", "-1 0 0")).unwrap().robot;
    for (q, dq, u) in lcg_states(3, 50, 5) {
        let a = r.forward_dynamics_aba(&q, &dq, &u);
        let c = r.forward_dynamics_crba(&q, &dq, &u);
        assert!(rel(&a, &c, 1.0) < 1e-10, "{a:?} {c:?}");
        let eps = 1e-6;
        let g = r.gravity_torques(&q);
        for k in 0..3 {
            let (mut qp, mut qm) = (q, q);
            qp[k] += eps;
            qm[k] -= eps;
            let grad = (r.potential_energy(&qp) - r.potential_energy(&qm)) / (2.0 * eps);
            assert!(
                (grad - g[k]).abs() < 1e-6 * g[k].abs().max(1.0),
                "joint {k}"
            );
        }
        // Flipping axes 2 and 3 is the same robot with q2, q3 (and their torques) negated.
        let neg = |x: &dynamics::Joints| joints(&[x[0], -x[1], -x[2]]);
        let m = r.mass_matrix(&q);
        let mf = flipped.mass_matrix(&neg(&q));
        assert!((m[(0, 0)] - mf[(0, 0)]).abs() < 1e-13 && (m[(0, 1)] + mf[(0, 1)]).abs() < 1e-13);
        let h = r.bias(&q, &dq);
        let hf = flipped.bias(&neg(&q), &neg(&dq));
        assert!(diff(&h, &neg(&hf)) < 1e-12, "{h:?} vs {hf:?}");
    }
}
