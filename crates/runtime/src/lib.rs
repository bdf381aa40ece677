//! The node runtime: everything a process of a run needs around its node's logic.
//!
//! - [`node`]: what a node is to the runtime (the plant's cycle, the controller's answer);
//!   [`answer_match`]: which received torque answers the cycle the plant waits for.
//! - [`deploy`]: how a loop is laid out ([`deploy::LoopSpec`]: schedule, transport,
//!   placement) and the one place that sets it up and runs it, for plant and controller.
//! - [`schedule`]: who runs the loop and when: lockstep, clocked real time, and the
//!   controller's serving loop; each written once, generic over the transport.
//! - [`transport`]: how a cycle's messages travel: iceoryx2 (between processes or
//!   threads), direct calls (in one thread), a Unix socket (a baseline).
//! - [`link`], [`namespace`], [`run_files`]: the iceoryx2 wiring (node, ports, QoS), a
//!   run's namespace (prefix, nodes alive or dead, cleanup) and its files (whose run,
//!   whose user); [`peer_liveness`]: what a look at a peer's node tells;
//!   [`stall_guard`]: a bound on iceoryx2 calls that could wait forever;
//!   [`startup_clue`]: what was seen of a peer that did not come up.
//! - [`wait`]: how a process waits for the sample it needs next (event, spin, hybrid);
//!   [`margin`]: how early it wakes before a sample or tick is due (adaptive).
//! - [`clock`], [`realtime`]: `CLOCK_MONOTONIC` time, absolute sleeps, pinning,
//!   SCHED_FIFO, mlockall, PM QoS.
//! - [`timing`]: the cycle timing accounting (latency histogram, misses).
//! - [`reports`]: the typed side files a process leaves in the run directory;
//!   [`out_file`]: how every file of a run directory is created (never through a link).
//! - [`mode`]: how a run is paced (lockstep, real time), for nodes and reports alike.
//! - [`cli`], [`termination`]: the arguments the process binaries share, their exit path;
//!   [`external_env`]: the environment a controller that is not built in learns its run from.
//! - [`two_host`]: what the two hosts of a two-host run share (bridge command line, keys,
//!   the bridge's report).

/// `eprintln!` that never panics. A process's stderr is its log file in the run's
/// output directory; when that disk is full, `eprintln!` would panic and take the
/// robot's loop down with a line nobody can read.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {{
        use ::std::io::Write as _;
        let _ = ::std::writeln!(::std::io::stderr(), $($arg)*);
    }};
}

pub mod answer_match;
pub mod cli;
pub mod clock;
pub mod delay;
pub mod deploy;
pub mod external_env;
pub mod link;
pub mod margin;
pub mod mode;
pub mod namespace;
pub mod node;
pub mod out_file;
pub mod peer_liveness;
pub mod realtime;
pub mod reports;
pub mod run_files;
pub mod schedule;
pub mod stall_guard;
pub mod startup_clue;
pub mod termination;
pub mod timing;
pub mod transport;
pub mod two_host;
pub mod wait;
