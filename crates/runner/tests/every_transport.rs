//! One loop, every transport: the paper scenarios in lockstep over direct calls, a Unix
//! socket, iceoryx2 between threads (`local`) and iceoryx2's inter-process service
//! (between threads here, each with its own node) give the same cycles bit for bit:
//! every state, every torque and every ground truth. Only stamps, latencies and the
//! host-stall flags, which are the clock's, may differ. The three-process runs are compared with the in-process
//! runner in `tests/tests/three_processes.rs`.

use controller::{Controller, ControllerNode};
use ipc_types::messages::{Process, State, Torque, Truth, cycle_flags, torque_flags};
use plant::PlantNode;
use runtime::link::{Delivery, Ipc, Link, Local};
use runtime::node::ControllerCycle;
use runtime::schedule::serve::{Serve, Supervision};
use runtime::schedule::{Lockstep, Schedule};
use runtime::transport::direct::Direct;
use runtime::transport::iceoryx::{IoxControllerPort, IoxPlantPort, WaitConfig};
use runtime::transport::tapped::TappedPort;
use runtime::transport::uds::{UdsControllerPort, UdsPlantPort};
use runtime::transport::{ControllerPort, PlantPort, Tap};
use runtime::wait::WaitStrategy;
use scenario::Scenario;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// What a cycle is, without the clock: the state sent, the torque that answered it and
/// the truth of the cycle, with every stamp and latency zeroed.
#[derive(Debug, Default, PartialEq)]
struct Cycles {
    states: Vec<State>,
    torques: Vec<Torque>,
    truths: Vec<Truth>,
}

impl Tap for Cycles {
    fn state(&mut self, s: &State) {
        self.states.push(State { stamp_ns: 0, ..*s });
    }
    fn torque(&mut self, t: &Torque) {
        self.torques.push(Torque {
            stamp_ns: 0,
            received_ns: 0,
            controller_id: 0,
            flags: t.flags & !torque_flags::HOST_STALL,
            ..*t
        });
    }
    fn truth(&mut self, t: &Truth) {
        self.truths.push(Truth {
            stamp_ns: 0,
            latency_ns: 0,
            stamps: Default::default(),
            flags: t.flags & !cycle_flags::HOST_STALL,
            state: State {
                stamp_ns: 0,
                ..t.state
            },
            ..*t
        });
    }
}

fn scenario(name: &str) -> Scenario {
    let mut s = Scenario::load(format!(
        "{}/../../scenarios/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    // Long enough for the observer to converge and the arm to move far.
    s.run.duration_s = 5.0;
    s.validate().unwrap();
    s
}

fn controller(s: &Scenario) -> ControllerNode {
    ControllerNode::new(Controller::from_scenario(s, "smdob").unwrap(), 42)
}

/// The plant node in lockstep over `port`, watched.
fn plant_over(s: &Scenario, port: impl PlantPort) -> Cycles {
    let mut tapped = TappedPort {
        port,
        tap: Cycles::default(),
    };
    let end = Lockstep {
        timeout: Duration::from_secs(10),
    }
    .run(&mut PlantNode::from_scenario(s), &mut tapped)
    .unwrap();
    assert_eq!(end.cycles_run, s.cycles());
    tapped.tap
}

/// Serves until the plant side is done.
struct UntilDone(Arc<AtomicBool>);

impl<P> Supervision<P> for UntilDone {
    fn idle(&mut self, _: &mut P) -> anyhow::Result<Option<String>> {
        Ok(self.0.load(Ordering::Relaxed).then(|| "done".into()))
    }
}

/// The controller node serving in a thread over the port `open` makes (with whatever
/// must live as long as it), the plant node in this thread over `plant`'s port.
fn threads<K, C: ControllerPort>(
    s: &Scenario,
    open: impl FnOnce() -> (K, C) + Send + 'static,
    plant: impl FnOnce() -> Cycles,
) -> Cycles {
    let done = Arc::new(AtomicBool::new(false));
    let (flag, mut node) = (done.clone(), controller(s));
    let server = std::thread::spawn(move || {
        let (_keep, mut port) = open();
        let serve = Serve {
            check_every_ns: 5_000_000,
            period_ns: None,
        };
        serve
            .run(&mut node, &mut port, &mut UntilDone(flag))
            .unwrap();
    });
    let cycles = plant();
    done.store(true, Ordering::Relaxed);
    server.join().unwrap();
    cycles
}

fn over_direct(s: &Scenario) -> Cycles {
    plant_over(s, Direct::new(controller(s), ()))
}

fn over_socket(s: &Scenario) -> Cycles {
    let (a, b) = std::os::unix::net::UnixStream::pair().unwrap();
    threads(
        s,
        move || ((), UdsControllerPort { stream: b }),
        || plant_over(s, UdsPlantPort { stream: a }),
    )
}

const SPIN: WaitConfig = WaitConfig {
    strategy: WaitStrategy::Hybrid,
    spin_ns: 50_000,
    wake_early_ns: 0,
    margin: runtime::margin::MarginMode::Fixed,
};

fn over_iceoryx<S: iceoryx2::prelude::Service>(s: &Scenario, run_id: &str) -> Cycles
where
    iceoryx2::port::listener::Listener<S>: iceoryx2::prelude::FileDescriptorBased,
{
    let id = run_id.to_string();
    threads(
        s,
        move || {
            let link = Link::<S>::open_as(&id, Process::Controller, Delivery::Lossless).unwrap();
            let port = IoxControllerPort::<S>::open(&link, SPIN, 42).unwrap();
            (link, port)
        },
        || {
            let link = Link::<S>::open_as(run_id, Process::Plant, Delivery::Lossless).unwrap();
            let mut port = IoxPlantPort::<S>::open(&link, SPIN).unwrap();
            port.handshake(&link, 0, Duration::from_secs(10)).unwrap();
            plant_over(s, port)
        },
    )
}

/// The first message that differs, both versions of it, so a failure says which field.
fn first_difference(reference: &Cycles, other: &Cycles) -> String {
    fn first<T: PartialEq + std::fmt::Debug>(what: &str, a: &[T], b: &[T]) -> Option<String> {
        if a.len() != b.len() {
            return Some(format!("{} {what}s against {}", b.len(), a.len()));
        }
        let k = a.iter().zip(b).position(|(x, y)| x != y)?;
        Some(format!(
            "{what} {k}:\n  direct: {:?}\n  other:  {:?}",
            a[k], b[k]
        ))
    }
    first("state", &reference.states, &other.states)
        .or_else(|| first("torque", &reference.torques, &other.torques))
        .or_else(|| first("truth", &reference.truths, &other.truths))
        .unwrap_or_default()
}

#[test]
fn one_scenario_gives_identical_cycles_over_every_transport() {
    for name in ["one_link", "two_link"] {
        let s = scenario(name);
        let reference = over_direct(&s);
        assert_eq!(reference.states.len() as u64, s.cycles());
        assert_eq!(reference.torques.len(), reference.truths.len());
        // The arm moved: a broken loop that sends zeros everywhere would also agree.
        assert!(reference.truths.last().unwrap().applied_u[0] != 0.0);
        let id = format!("t-transports-{}-{name}", std::process::id());
        for (transport, cycles) in [
            ("unix socket", over_socket(&s)),
            (
                "iceoryx2 local",
                over_iceoryx::<Local>(&s, &format!("{id}-l")),
            ),
            ("iceoryx2 ipc", over_iceoryx::<Ipc>(&s, &format!("{id}-i"))),
        ] {
            if cycles != reference {
                panic!(
                    "{name}: {transport} differs from direct calls: {}",
                    first_difference(&reference, &cycles)
                );
            }
        }
        runtime::namespace::remove_run_files(&format!("{id}-i")).unwrap();
        assert_eq!(
            runtime::namespace::run_files(&format!("{id}-i")),
            Vec::<std::path::PathBuf>::new()
        );
    }
}

/// The controller node answers states whatever their order of arrival; what matters for
/// identity is that the same states reach it. A controller that saw a different state
/// would answer differently: check that the comparison above can fail.
#[test]
fn a_perturbed_controller_is_told_apart() {
    let s = scenario("one_link");
    let reference = over_direct(&s);
    struct Off(ControllerNode);
    impl ControllerCycle for Off {
        fn answer(&mut self, state: &State, at: u64) -> runtime::node::ControllerReply {
            let mut a = self.0.answer(state, at);
            if state.seq == 1234 {
                a.torque.u[0] += 1e-12;
            }
            a
        }
    }
    let perturbed = plant_over(&s, Direct::new(Off(controller(&s)), ()));
    assert_ne!(perturbed, reference);
    assert_eq!(perturbed.states[..1235], reference.states[..1235]);
}
