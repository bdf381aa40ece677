//! Message layouts. All are `#[repr(C)]`, fixed size and `ZeroCopySend` with a stable
//! type name, so a sample is written in place in shared memory and never serialised.
//! Every message carries the cycle it belongs to (`seq`), a `CLOCK_MONOTONIC` stamp in
//! nanoseconds taken when it was sent, and the number of joints used (`dof`).

use crate::Joints;
use iceoryx2::prelude::ZeroCopySend;

/// Measured joint state of cycle `seq`, what a real robot's encoders give (plant -> controller).
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("hil::State")]
#[repr(C)]
pub struct State {
    pub seq: u64,
    pub stamp_ns: u64,
    /// Simulation time of this sample (s).
    pub t: f64,
    pub dof: u32,
    /// [`plant_flags`] of the plant at this sample.
    pub flags: u32,
    pub q: Joints,
    pub dq: Joints,
}

/// Torque command answering state `answers` (controller -> plant).
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("hil::Torque")]
#[repr(C)]
pub struct Torque {
    /// The state seq this torque answers; the plant rejects any other as stale.
    pub answers: u64,
    pub stamp_ns: u64,
    /// Identifies one controller incarnation (pid and start time); a new value after a
    /// restart is how the plant knows a fresh controller took over.
    pub controller_id: u64,
    pub dof: u32,
    pub _reserved: u32,
    pub u: Joints,
}

/// Ground truth of cycle `seq` for evaluation only (plant -> monitor). The controller
/// must never subscribe to it.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("hil::Truth")]
#[repr(C)]
pub struct Truth {
    pub seq: u64,
    pub stamp_ns: u64,
    pub t: f64,
    pub dof: u32,
    /// [`cycle_flags`] describing what happened in this cycle.
    pub flags: u32,
    /// State published -> answering torque received (ns); 0 when no torque arrived in time.
    pub latency_ns: u64,
    /// True acceleration at (t_k, x_k) with the torque applied in this cycle.
    pub qdd: Joints,
    /// External disturbance d(t_k).
    pub disturbance: Joints,
    /// Torque the plant applied this cycle (accepted, held or zero when braked).
    pub applied_u: Joints,
}

/// Controller telemetry answering state `seq` (controller -> monitor).
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("hil::Telemetry")]
#[repr(C)]
pub struct Telemetry {
    pub seq: u64,
    pub stamp_ns: u64,
    pub t: f64,
    /// Messages this controller incarnation has sent, counting from 0: a gap means a
    /// telemetry sample was lost (a gap in `seq` may only mean a skipped state).
    pub count: u64,
    pub controller_id: u64,
    pub dof: u32,
    pub _reserved: u32,
    pub qd: Joints,
    pub e1: Joints,
    /// Disturbance estimate used in this torque.
    pub dhat: Joints,
    /// Observer's velocity estimate.
    pub xhat: Joints,
    /// f0(x_k) + B0(x_k) u_k: the nominal model's acceleration with this torque.
    pub nominal_acc: Joints,
    pub u: Joints,
}

/// Something worth recording that is not a per-cycle sample: plant safety reactions,
/// injected faults, process announcements (any process -> monitor).
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("hil::Event")]
#[repr(C)]
pub struct Event {
    /// Plant cycle the event refers to (or the last one the sender saw).
    pub seq: u64,
    pub stamp_ns: u64,
    pub t: f64,
    /// [`EventKind`] as u32.
    pub kind: u32,
    /// [`Process`] that raised it, as u32.
    pub source: u32,
    /// Kind-specific number (e.g. a count, a pid, a duration in ns).
    pub value: u64,
}

/// Start-up and liveness announcements on the `control` service.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("hil::Announce")]
#[repr(C)]
pub struct Announce {
    /// [`Process`] as u32.
    pub process: u32,
    /// [`AnnounceKind`] as u32.
    pub kind: u32,
    pub pid: u32,
    pub _reserved: u32,
    pub instance_id: u64,
    pub stamp_ns: u64,
    /// For `RunEnd`: the last cycle the plant ran.
    pub cycles: u64,
}

/// Bits of [`State::flags`].
pub mod plant_flags {
    /// The brake is engaged and `safe_stop` latched.
    pub const BRAKED: u32 = 1 << 0;
}

/// Bits of [`Truth::flags`].
pub mod cycle_flags {
    /// No valid torque arrived before the deadline; the previous one was held.
    pub const MISSED: u32 = 1 << 0;
    /// A torque answering an older state was received and rejected in this cycle.
    pub const STALE_REJECTED: u32 = 1 << 1;
    /// A non-finite torque was received and rejected in this cycle.
    pub const NONFINITE_REJECTED: u32 = 1 << 2;
    /// The applied torque was clipped at the actuator limit.
    pub const SATURATED: u32 = 1 << 3;
    /// The brake was engaged during this cycle.
    pub const BRAKED: u32 = 1 << 4;
    /// A torque of the wrong dimension was received and rejected.
    pub const MALFORMED_REJECTED: u32 = 1 << 5;
}

macro_rules! wire_enum {
    ($(#[$m:meta])* $name:ident { $($(#[$vm:meta])* $variant:ident = $value:expr => $text:expr),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u32)]
        pub enum $name { $($(#[$vm])* $variant = $value),+ }

        impl $name {
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            pub fn from_u32(value: u32) -> Option<$name> {
                match value { $($value => Some($name::$variant),)+ _ => None }
            }

            pub fn as_str(self) -> &'static str {
                match self { $($name::$variant => $text),+ }
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl std::str::FromStr for $name {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                $name::ALL.iter().copied().find(|v| v.as_str() == s).ok_or_else(|| {
                    let known: Vec<&str> = $name::ALL.iter().map(|v| v.as_str()).collect();
                    format!("unknown {} `{s}` (expected one of: {})", stringify!($name).to_lowercase(), known.join(", "))
                })
            }
        }
    };
}

wire_enum!(
    /// The three processes of a run.
    Process {
        Plant = 1 => "plant",
        Controller = 2 => "controller",
        Monitor = 3 => "monitor",
        Supervisor = 4 => "supervisor",
    }
);

wire_enum!(
    /// What an [`Announce`] says.
    AnnounceKind {
        /// A process is up with its ports created.
        Hello = 1 => "hello",
        /// A process is leaving cleanly.
        Goodbye = 2 => "goodbye",
        /// The plant finished its last cycle; `cycles` holds how many it ran.
        RunEnd = 3 => "run_end",
        /// The plant ran cycle 0 at `stamp_ns`: run time starts here.
        Started = 4 => "started",
    }
);

wire_enum!(
    /// What an [`Event`] reports.
    EventKind {
        /// Plant: consecutive misses exceeded `hold_misses`; brake engaged (value = misses).
        BrakeEngaged = 1 => "brake_engaged",
        /// Plant: a new controller delivered `rearm_on_time` on-time torques; brake released.
        Rearmed = 2 => "rearmed",
        /// Plant: first missed deadline after on-time cycles (value = 1).
        DeadlineMissed = 3 => "deadline_missed",
        /// Plant: torques arrived on time again after misses (value = run length of misses).
        DeadlineRecovered = 4 => "deadline_recovered",
        /// Plant: a different controller instance answered (value = low 32 bits of its pid).
        ControllerChanged = 5 => "controller_changed",
        /// Plant or monitor: the controller process is gone (dead node).
        ControllerLost = 6 => "controller_lost",
        /// Controller or monitor: the plant process is gone or silent.
        PlantLost = 7 => "plant_lost",
        /// Supervisor: a fault was injected (value = pid; detail is in the fault log).
        FaultInjected = 8 => "fault_injected",
        /// Plant: a non-finite torque was rejected.
        NonFiniteTorque = 9 => "nonfinite_torque",
        /// Plant: stale torques were rejected after a stall (value = count this cycle).
        StaleTorque = 10 => "stale_torque",
    }
);
