//! Why a cycle missed its deadline, from the cycle's stamps: the state's trip to the
//! controller, the controller's work, the torque's trip back. A miss whose torque never
//! came is silent at first. If the torque arrives later (drained as a stale one), its
//! stamps explain the miss after all; if the controller skipped the state (it woke to
//! find a newer one), its next answer says when it first took a state after this one
//! was sent: after the deadline means it woke late.

use ipc_types::messages::torque_flags;
use runtime::node::Answer;
use runtime::timing::MissCauses;

/// Misses still unexplained, remembered until their torque turns up (a short ring:
/// torques later than this many cycles are not waited for).
const PENDING: usize = 64;

/// An unexplained miss.
#[derive(Debug, Clone, Copy, Default)]
struct Silent {
    k: u64,
    sent_ns: u64,
    deadline_ns: u64,
    stalled: bool,
}

#[derive(Debug)]
pub struct MissExplainer {
    pending: [Option<Silent>; PENDING],
    /// Occupied slots of `pending` (nothing to scan when zero, the usual case).
    waiting: usize,
}

impl Default for MissExplainer {
    fn default() -> Self {
        MissExplainer {
            pending: [None; PENDING],
            waiting: 0,
        }
    }
}

/// Which of the partitioning causes an answer of a missed cycle shows.
fn cause_of(answer: &Answer, sent_ns: u64, deadline_ns: u64) -> Cause {
    let t = &answer.torque;
    if t.stamp_ns <= deadline_ns {
        return Cause::TorqueSeen;
    }
    let woke = t.received_ns.saturating_sub(sent_ns);
    let computed = t.stamp_ns.saturating_sub(t.received_ns);
    if woke > computed {
        Cause::ControllerWoke
    } else {
        Cause::ControllerComputed
    }
}

/// The part of the cycle that took too long.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Cause {
    ControllerWoke,
    ControllerComputed,
    TorqueSeen,
}

impl Cause {
    fn count(self, causes: &mut MissCauses) -> &mut u64 {
        match self {
            Cause::ControllerWoke => &mut causes.controller_woke_late,
            Cause::ControllerComputed => &mut causes.controller_computed_late,
            Cause::TorqueSeen => &mut causes.torque_seen_late,
        }
    }
}

/// One missed cycle as the plant saw it.
#[derive(Debug, Clone, Copy, Default)]
pub struct Miss<'a> {
    pub k: u64,
    /// When the cycle's state was sent.
    pub sent_ns: u64,
    pub deadline_ns: u64,
    /// The answer that arrived too late (sent after the deadline), if any.
    pub late: Option<&'a Answer>,
    /// An answer came but was unusable (non-finite, malformed, impossible stamps).
    pub rejected: bool,
    /// The controller broke the contract: the answer's stamps were impossible, or it
    /// answered a cycle not sent yet instead of this one.
    pub violated: bool,
    /// A host stall was seen around the cycle.
    pub stalled: bool,
    /// The plant itself was late at the tick.
    pub plant_late: bool,
}

/// Whether an answer says its controller noticed a host stall.
pub fn answer_stalled(answer: &Answer) -> bool {
    answer.torque.flags & torque_flags::HOST_STALL != 0
}

impl MissExplainer {
    /// Counts one missed cycle under its cause.
    pub fn miss(&mut self, causes: &mut MissCauses, miss: Miss) {
        causes.plant_late_at_tick += u64::from(miss.plant_late);
        let stalled = miss.stalled || miss.late.is_some_and(answer_stalled);
        causes.with_host_stall += u64::from(stalled);
        if miss.violated {
            // Nothing to wait for: the controller did answer, against the contract.
            causes.contract_violated += 1;
            return;
        }
        match miss.late {
            Some(answer) if !miss.rejected => {
                *cause_of(answer, miss.sent_ns, miss.deadline_ns).count(causes) += 1
            }
            _ => {
                causes.controller_silent += 1;
                if !miss.rejected {
                    let slot = &mut self.pending[(miss.k as usize) % PENDING];
                    // A miss 64 cycles old that is still silent stays silent.
                    self.waiting += usize::from(slot.is_none());
                    *slot = Some(Silent {
                        k: miss.k,
                        sent_ns: miss.sent_ns,
                        deadline_ns: miss.deadline_ns,
                        stalled,
                    });
                }
            }
        }
    }

    /// An answer arrived (on time, or drained as a stale one): it explains the silent
    /// miss of its own cycle by its stamps, and every earlier silent miss whose deadline
    /// passed before the controller took this state, as the controller waking late.
    pub fn answered(&mut self, causes: &mut MissCauses, answer: &Answer) {
        let t = &answer.torque;
        // Stamps out of order explain nothing (their own cycle's check is the node's).
        let ordered =
            t.received_ns != 0 && t.received_ns <= t.stamp_ns && t.stamp_ns <= answer.seen_ns;
        if self.waiting == 0 || !ordered {
            return;
        }
        for slot in &mut self.pending {
            let Some(silent) = *slot else { continue };
            let cause = if silent.k == t.answers {
                cause_of(answer, silent.sent_ns, silent.deadline_ns)
            } else if silent.k < t.answers && t.received_ns > silent.deadline_ns {
                Cause::ControllerWoke
            } else {
                continue;
            };
            *slot = None;
            self.waiting -= 1;
            causes.controller_silent -= 1;
            *cause.count(causes) += 1;
            if answer_stalled(answer) && !silent.stalled {
                causes.with_host_stall += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::messages::Torque;

    fn answer(k: u64, received: u64, sent: u64, flags: u32) -> Answer {
        Answer {
            torque: Torque {
                answers: k,
                received_ns: received,
                stamp_ns: sent,
                flags,
                ..Default::default()
            },
            seen_ns: sent + 1_000,
        }
    }

    /// A cycle whose state was sent at 0 with its deadline at 1 ms.
    fn window() -> Miss<'static> {
        Miss {
            deadline_ns: 1_000_000,
            ..Default::default()
        }
    }

    #[test]
    fn stamps_tell_waking_from_computing_from_the_way_back() {
        let (mut e, mut c) = (MissExplainer::default(), MissCauses::default());
        // State sent at 0, deadline at 1000 us; (received, sent) stamps of the answers.
        for (k, (received, sent)) in [(900_000, 1_100_000), (50_000, 1_100_000), (50_000, 900_000)]
            .into_iter()
            .enumerate()
        {
            let late = answer(k as u64, received, sent, 0);
            e.miss(
                &mut c,
                Miss {
                    k: k as u64,
                    late: Some(&late),
                    ..window()
                },
            );
        }
        assert_eq!(
            (
                c.controller_woke_late,
                c.controller_computed_late,
                c.torque_seen_late
            ),
            (1, 1, 1)
        );
        assert_eq!(c.with_host_stall, 0);
    }

    #[test]
    fn a_silent_miss_is_explained_when_its_torque_turns_up() {
        let (mut e, mut c) = (MissExplainer::default(), MissCauses::default());
        e.miss(
            &mut c,
            Miss {
                k: 7,
                plant_late: true,
                ..window()
            },
        );
        assert_eq!((c.controller_silent, c.plant_late_at_tick), (1, 1));
        // Its torque arrives in the next cycle: the controller woke 3 ms late in a stall.
        e.answered(
            &mut c,
            &answer(7, 3_000_000, 3_001_000, torque_flags::HOST_STALL),
        );
        assert_eq!((c.controller_silent, c.controller_woke_late), (0, 1));
        assert_eq!(c.with_host_stall, 1);
        // The same torque again, or one of a cycle that did not miss, changes nothing.
        e.answered(&mut c, &answer(7, 3_000_000, 3_001_000, 0));
        e.answered(&mut c, &answer(8, 0, 0, 0));
        assert_eq!((c.controller_silent, c.controller_woke_late), (0, 1));
    }

    #[test]
    fn a_skipped_state_is_explained_by_when_the_controller_took_the_next_one() {
        let (mut e, mut c) = (MissExplainer::default(), MissCauses::default());
        // Cycles 10 and 11 silent (deadlines at 1 and 2 ms); cycle 12's answer shows the
        // controller first took a state at 2.5 ms: it slept through both deadlines.
        for k in [10, 11] {
            let deadline_ns = (k - 9) * 1_000_000;
            e.miss(
                &mut c,
                Miss {
                    k,
                    deadline_ns,
                    ..window()
                },
            );
        }
        assert_eq!(c.controller_silent, 2);
        e.answered(&mut c, &answer(12, 2_500_000, 2_510_000, 0));
        assert_eq!((c.controller_silent, c.controller_woke_late), (0, 2));
        // An earlier silent miss whose deadline came after the controller took a newer
        // state is left silent: the controller was awake, the state is what went missing.
        e.miss(
            &mut c,
            Miss {
                k: 20,
                deadline_ns: 9_000_000,
                ..window()
            },
        );
        e.answered(&mut c, &answer(21, 8_000_000, 8_010_000, 0));
        assert_eq!((c.controller_silent, c.controller_woke_late), (1, 2));
    }

    #[test]
    fn a_contract_violation_is_its_own_cause_and_is_not_waited_for() {
        let (mut e, mut c) = (MissExplainer::default(), MissCauses::default());
        let impossible = answer(3, 5, 2, 0);
        e.miss(
            &mut c,
            Miss {
                k: 3,
                late: Some(&impossible),
                rejected: true,
                violated: true,
                ..window()
            },
        );
        assert_eq!((c.contract_violated, c.controller_silent), (1, 0));
        // Its stamps, out of order, explain nothing later either.
        e.miss(&mut c, Miss { k: 4, ..window() });
        e.answered(&mut c, &answer(4, 2_000_000, 1_500_000, 0));
        assert_eq!((c.controller_silent, c.classified()), (1, 0));
    }

    #[test]
    fn a_rejected_answer_counts_as_silent_and_is_not_waited_for() {
        let (mut e, mut c) = (MissExplainer::default(), MissCauses::default());
        let unusable = answer(3, 1, 2, 0);
        e.miss(
            &mut c,
            Miss {
                k: 3,
                late: Some(&unusable),
                rejected: true,
                stalled: true,
                ..window()
            },
        );
        assert_eq!((c.controller_silent, c.with_host_stall), (1, 1));
        e.answered(&mut c, &answer(3, 1, 2, 0));
        assert_eq!(c.controller_silent, 1);
    }
}
