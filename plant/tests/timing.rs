//! Cost of one control period (not asserted; run with
//! `cargo test -p plant --release --test timing -- --ignored --nocapture`).

mod common;

use common::*;
use plant::Plant;
use std::hint::black_box;
use std::time::Instant;

fn ns_per_period(name: &str, substeps: u32) -> f64 {
    let mut s = load(name);
    s.plant.substeps = substeps;
    let mut p = Plant::from_scenario(&s);
    let u = joints(&vec![1.0; p.dof()]);
    let cycles = 2_000_000u64;
    let start = Instant::now();
    for k in 0..cycles {
        // Reset keeps the state in the paper's range while the loop runs for seconds.
        if k % 40_000 == 0 {
            let zero = [0.0; plant::MAX_DOF];
            p.set_state(&zero, &zero);
        }
        p.step_period(black_box(s.time_of_cycle(k % 40_000)), black_box(&u));
    }
    black_box(p.q());
    start.elapsed().as_nanos() as f64 / cycles as f64
}

#[test]
#[ignore]
fn report_ns_per_step_period() {
    for (name, substeps) in [("one_link", 1), ("two_link", 1), ("two_link", 4)] {
        println!(
            "{name}, {substeps} substep(s): {:.1} ns per step_period",
            ns_per_period(name, substeps)
        );
    }
}
