//! The enumerations carried as `u32` in messages (who sent it, what it announces, what
//! it reports), with their names: the same names appear in JSON files and recordings,
//! so a kind is typed from the wire to every reader.

macro_rules! wire_enum {
    ($(#[$m:meta])* $name:ident { $($(#[$vm:meta])* $variant:ident = $value:expr => $text:expr),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
        #[repr(u32)]
        pub enum $name { $($(#[$vm])* #[serde(rename = $text)] $variant = $value),+ }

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
    /// The processes of a run (plant, controller, monitor), and those around it.
    Process {
        Plant = 1 => "plant",
        Controller = 2 => "controller",
        Monitor = 3 => "monitor",
        Supervisor = 4 => "supervisor",
        /// A read-only observer of a live run (`hil top`): never in the loop, never counted.
        Viewer = 5 => "viewer",
        /// Forwards a run's services between two hosts (two-host runs only).
        Bridge = 6 => "bridge",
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
        /// Plant: a torque for another number of joints was rejected (value = its dof).
        MalformedTorque = 11 => "malformed_torque",
        /// Plant: its state became non-finite; it braked and stopped the run.
        StateDiverged = 12 => "state_diverged",
        /// Plant: a controller announced itself with another contract version and was
        /// refused: it cannot re-arm the plant (value = its contract version).
        ContractRefused = 13 => "contract_refused",
        /// Bridge: nothing heard from the peer host's bridge for its silence threshold
        /// (value = ns since it was last heard): the network is partitioned or the peer gone.
        PeerBridgeLost = 14 => "peer_bridge_lost",
        /// Bridge: the peer host's bridge is heard again (value = ns of silence).
        PeerBridgeRestored = 15 => "peer_bridge_restored",
        /// Plant: torques claiming to answer a cycle whose state was not sent yet were
        /// dropped, a contract violation (value = the furthest cycle claimed).
        FutureTorque = 16 => "future_torque",
        /// Plant: a torque whose stamps are impossible was rejected, a contract violation
        /// (value = the [`StampFault`] found).
        ImpossibleStamps = 17 => "impossible_stamps",
    }
);

wire_enum!(
    /// Why a torque's stamps are impossible (the value of an `impossible_stamps` event),
    /// the first found in this order. A torque's stamps are ordered on the one clock of
    /// the host: state sent <= state received (`received_ns`) <= torque sent
    /// (`stamp_ns`) <= torque seen by the plant, and none of them is zero.
    StampFault {
        /// `received_ns` or `stamp_ns` is 0 (not set).
        Zero = 1 => "zero",
        /// The torque was sent before its state was.
        SentBeforeStateSent = 2 => "sent_before_state_sent",
        /// The controller received the state before the plant sent it.
        ReceivedBeforeStateSent = 3 => "received_before_state_sent",
        /// The controller received the state after it sent the torque.
        ReceivedAfterSent = 4 => "received_after_sent",
        /// The torque was sent after the plant saw it: in the future of the plant's clock.
        SentAfterSeen = 5 => "sent_after_seen",
    }
);
