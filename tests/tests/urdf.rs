//! URDF robots through the real binaries: the 7-joint arm in lockstep equals the
//! in-process run bit for bit (the children load the run directory's copy of the
//! scenario, whose URDF path is absolute), and `hil model` prints a consistent model or
//! one clear line.

use hil_tests::*;
use std::time::Duration;

const LONG: Duration = Duration::from_secs(120);

#[test]
fn panda_lockstep_equals_in_process_bit_for_bit() {
    let _rt = realtime_lock();
    for controller in ["smdob", "pd"] {
        let (lockstep, lockstep_dir, id) = lockstep_matching_in_process("panda", controller);
        assert_eq!(lockstep["dof"], 7);
        assert_eq!(lockstep["cycles"], 20_000);
        assert_eq!(lockstep["recording"]["lost"], 0);
        assert_eq!(
            lockstep["tracking"]["rms_e1_second_half"]
                .as_array()
                .map(Vec::len),
            Some(7)
        );
        // The copy the children loaded names the URDF by an absolute path.
        let copy = std::fs::read_to_string(lockstep_dir.path().join("scenario.toml")).unwrap();
        let robots = workspace_dir().join("robots").canonicalize().unwrap();
        assert!(
            copy.contains(&format!("path = \"{}/panda.urdf\"", robots.display())),
            "{copy}"
        );
        for figure in ["tracking.png", "effort.png"] {
            assert!(lockstep_dir.path().join(figure).exists(), "{figure}");
        }
        assert!(shared_memory_of(&id).is_empty());
    }
}

fn model(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["model"];
    all.extend_from_slice(args);
    let out = hil(&all, LONG);
    assert_success(&out, &format!("hil {}", all.join(" ")));
    serde_json::from_slice(&out.stdout).expect("hil model prints JSON")
}

fn vector(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn hil_model_prints_a_consistent_model_as_json() {
    let urdf = workspace_dir().join("robots/panda.urdf");
    let urdf = urdf.to_string_lossy();
    let (q, dq, u) = (
        "0.1,-0.7,0.3,-2.0,0.4,1.5,0.6",
        "0.5,-0.3,0.2,0.1,-1.0,0.7,1.2",
        "1,-2,0.5,3,-0.2,0.1,-0.05",
    );
    let m = model(&[&urdf, "--q", q, "--dq", dq, "--u", u]);
    assert_eq!(m["robot"], "panda");
    assert_eq!(m["dof"], 7);
    assert_eq!(m["joints"][3]["effort_limit"], 87.0);
    let mm: Vec<Vec<f64>> = m["M"].as_array().unwrap().iter().map(vector).collect();
    assert_eq!(mm.len(), 7);
    let (h, fr, qdd, uu) = (
        vector(&m["h"]),
        vector(&m["friction"]),
        vector(&m["qdd"]),
        vector(&m["u"]),
    );
    // M qdd + h + friction = u, and M is symmetric.
    for i in 0..7 {
        let lhs: f64 = (0..7).map(|j| mm[i][j] * qdd[j]).sum::<f64>() + h[i] + fr[i];
        assert!((lhs - uu[i]).abs() < 1e-9, "row {i}: {lhs} vs {}", uu[i]);
        for (j, row) in mm.iter().enumerate() {
            assert_eq!(mm[i][j], row[i]);
        }
    }
    // At rest, h is the gravity torque; without gravity it vanishes.
    let rest = model(&[&urdf, "--q", q]);
    assert_eq!(rest["h"], rest["gravity"]);
    let free = model(&[&urdf, "--q", q, "--gravity", "0,0,0"]);
    assert!(vector(&free["gravity"]).iter().all(|&g| g == 0.0));
    assert!(m["warnings"].as_array().unwrap().is_empty());
}

#[test]
fn hil_model_mistakes_are_one_line_and_a_non_zero_exit() {
    let urdf = workspace_dir().join("robots/panda.urdf");
    let urdf = urdf.to_string_lossy().into_owned();
    let dir = TempDir::new("urdf-bad");
    let branching = dir.path().join("tree.urdf");
    std::fs::write(
        &branching,
        r#"<robot name="tree"><link name="base"/>
           <joint name="a" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/><limit effort="1" velocity="1" lower="-1" upper="1"/></joint>
           <joint name="b" type="revolute"><parent link="base"/><child link="l2"/><axis xyz="0 0 1"/><limit effort="1" velocity="1" lower="-1" upper="1"/></joint>
           <link name="l1"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
           <link name="l2"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>"#,
    )
    .unwrap();
    let branching = branching.to_string_lossy().into_owned();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec![&urdf, "--q", "1,2,3"],
            "--q: needs 7 values (one per moving joint of `panda`), got 3",
        ),
        (
            vec![&urdf, "--dq", "1,x,3,4,5,6,7"],
            "--dq: `x` is not a number",
        ),
        (vec![&urdf, "--gravity", "0,0"], "--gravity: needs 3 values"),
        (
            vec!["/nonexistent/arm.urdf"],
            "cannot read /nonexistent/arm.urdf",
        ),
        (
            vec![&branching],
            "link `base` branches into two moving chains (joints `a` and `b`)",
        ),
        (vec![], "a URDF file is needed"),
    ];
    for (args, expected) in cases {
        let mut all = vec!["model"];
        all.extend_from_slice(&args);
        let out = hil(&all, LONG);
        let stderr = text(&out.stderr);
        assert!(!out.status.success(), "{all:?} should fail");
        let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{all:?}: {stderr}");
        assert!(
            lines[0].contains(expected),
            "{all:?}: `{}` lacks `{expected}`",
            lines[0]
        );
    }
    // A scenario naming a missing URDF stops `hil run` before anything starts.
    let scenario = dir.path().join("s.toml");
    let text_ = std::fs::read_to_string(workspace_dir().join("scenarios/panda.toml"))
        .unwrap()
        .replace("../robots/panda.urdf", "../robots/missing.urdf");
    std::fs::write(&scenario, text_).unwrap();
    let s = scenario.to_string_lossy().into_owned();
    let out_dir = dir.path().join("out").to_string_lossy().into_owned();
    let out = hil(
        &[
            "run",
            "--mode",
            "offline",
            "--scenario",
            &s,
            "--out",
            &out_dir,
        ],
        LONG,
    );
    let stderr = text(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("invalid field `plant.model.path`: cannot read `../robots/missing.urdf`"),
        "{stderr}"
    );
    assert!(
        !std::path::Path::new(&out_dir).exists(),
        "nothing was started"
    );
}

#[test]
fn a_urdf_nested_twenty_thousand_deep_is_refused_in_one_line_not_a_stack_overflow() {
    let dir = TempDir::new("urdf-deep");
    let deep = dir.path().join("deep.urdf");
    let depth = 20_000;
    std::fs::write(
        &deep,
        format!(
            "<robot name=\"deep\"><link name=\"base\">{}{}</link></robot>",
            "<visual>".repeat(depth),
            "</visual>".repeat(depth)
        ),
    )
    .unwrap();
    let out = hil(&["model", &deep.to_string_lossy()], LONG);
    let stderr = text(&out.stderr);
    // A stack overflow aborts (SIGABRT, exit status 134 through a shell).
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}: {stderr}",
        describe(&out.status)
    );
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(
        lines[0].contains("nests elements more than 100 deep (line 1)"),
        "{stderr}"
    );
}
