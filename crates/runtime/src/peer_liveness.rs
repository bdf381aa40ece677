//! What a process may conclude from looking at its peer's iceoryx2 node now and then.
//!
//! A node that is alive says nothing; a node left behind by a process that died names
//! it. An absent node is ambiguous: on one host it is a peer that died and whose node
//! was cleaned up, but on a two-host run the peer never had a node here (a bridge stands
//! for it), and a network partition must not pass for a death. So an absent node counts
//! as a loss only for a peer whose node this process has seen, and only at two looks in
//! a row (a peer ending the run between the two would have said so).

use crate::namespace::PeerState;

/// How a peer was lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeerLoss {
    /// Its node is left behind by a process that is no longer running.
    Died { pid: u32 },
    /// Its node, seen before, is gone without the run having ended.
    Vanished,
}

/// The looks at one peer's node over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PeerLiveness {
    seen: bool,
    absent_looks: u32,
}

impl PeerLiveness {
    /// Whether the peer ever had a node on this host.
    pub fn seen(&self) -> bool {
        self.seen
    }

    /// One look at the peer's node: `Some` when the peer is lost.
    pub fn observe(&mut self, state: PeerState) -> Option<PeerLoss> {
        match state {
            PeerState::Alive(_) => {
                self.seen = true;
                self.absent_looks = 0;
                None
            }
            PeerState::Dead(pid) => {
                self.seen = true;
                Some(PeerLoss::Died { pid })
            }
            PeerState::Absent if self.seen => {
                self.absent_looks += 1;
                (self.absent_looks >= 2).then_some(PeerLoss::Vanished)
            }
            PeerState::Absent => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_peer_never_seen_here_is_never_lost_by_its_absence() {
        // The controller's host of a two-host run: the plant's node is on the other host.
        let mut peer = PeerLiveness::default();
        for _ in 0..10 {
            assert_eq!(peer.observe(PeerState::Absent), None);
        }
        assert!(!peer.seen());
    }

    #[test]
    fn a_seen_peer_is_lost_at_the_second_absent_look_in_a_row() {
        let mut peer = PeerLiveness::default();
        assert_eq!(peer.observe(PeerState::Alive(7)), None);
        assert_eq!(peer.observe(PeerState::Absent), None);
        assert_eq!(peer.observe(PeerState::Alive(7)), None);
        assert_eq!(peer.observe(PeerState::Absent), None);
        assert_eq!(peer.observe(PeerState::Absent), Some(PeerLoss::Vanished));
    }

    #[test]
    fn a_dead_node_names_the_process_at_once() {
        let mut peer = PeerLiveness::default();
        assert_eq!(
            peer.observe(PeerState::Dead(42)),
            Some(PeerLoss::Died { pid: 42 })
        );
        assert!(peer.seen());
    }
}
