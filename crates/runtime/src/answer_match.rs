//! Which torque answers the cycle the plant waits for: the one rule every transport's
//! `wait_answer` applies to each torque it receives (docs/CONTRACT.md, "The deadline
//! rule and what the plant does with a torque").
//!
//! - `answers == seq`: the answer ([`AnswerMatch::Ready`]);
//! - `answers < seq`: stale, an answer to an earlier state that came too late (after a
//!   stall the queued ones come out late): drained and counted;
//! - `answers > seq`: an answer to a state the plant has not sent yet, which no
//!   controller can have received: a contract violation, drained and counted apart.

use crate::clock::now_ns;
use ipc_types::messages::Torque;

/// A torque as the plant's port delivered it: the message and when the plant saw it
/// (`CLOCK_MONOTONIC` ns, the clock of every stamp).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Answer {
    pub torque: Torque,
    pub seen_ns: u64,
}

/// Torques answering earlier cycles, drained and dropped while waiting for the current
/// one: how many, and the newest (whose stamps explain the miss of its own cycle).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StaleTorques {
    pub count: u32,
    pub newest: Option<Answer>,
}

impl StaleTorques {
    pub fn drop_one(&mut self, answer: Answer) {
        self.count += 1;
        if self
            .newest
            .is_none_or(|n| n.torque.answers <= answer.torque.answers)
        {
            self.newest = Some(answer);
        }
    }
}

/// How a received torque's `answers` relates to the cycle the plant waits for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AnswerMatch {
    /// It answers the cycle.
    Ready,
    /// It answers an earlier cycle.
    Stale,
    /// It claims to answer a cycle whose state has not been sent.
    FromTheFuture,
}

impl AnswerMatch {
    /// The match of a torque answering `answers` while the plant waits for `seq`.
    pub fn of(answers: u64, seq: u64) -> AnswerMatch {
        match answers.cmp(&seq) {
            std::cmp::Ordering::Equal => AnswerMatch::Ready,
            std::cmp::Ordering::Less => AnswerMatch::Stale,
            std::cmp::Ordering::Greater => AnswerMatch::FromTheFuture,
        }
    }
}

/// Torques answering a cycle not yet sent, drained while waiting for the current one.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FutureAnswers {
    pub count: u32,
    /// The furthest cycle one of them claimed to answer.
    pub furthest: u64,
}

/// The torques drained while waiting for one cycle's answer that did not answer it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct UnmatchedTorques {
    pub stale: StaleTorques,
    pub future: FutureAnswers,
}

impl UnmatchedTorques {
    /// Applies [`AnswerMatch`] to a torque received while waiting for cycle `seq`: the
    /// answer if it answers `seq`, otherwise counted here and `None`.
    pub fn sort(&mut self, seq: u64, answer: Answer) -> Option<Answer> {
        match AnswerMatch::of(answer.torque.answers, seq) {
            AnswerMatch::Ready => Some(answer),
            AnswerMatch::Stale => {
                self.stale.drop_one(answer);
                None
            }
            AnswerMatch::FromTheFuture => {
                self.future.count += 1;
                self.future.furthest = self.future.furthest.max(answer.torque.answers);
                None
            }
        }
    }
}

/// One cycle's wait for its answer, as a transport's `wait_answer` is given it: the
/// cycle, how long it may wait, and where the torques that do not answer it are
/// counted. A transport hands every torque it receives to [`AnswerWait::offer`].
#[derive(Debug)]
pub struct AnswerWait<'a> {
    pub seq: u64,
    /// `CLOCK_MONOTONIC` ns until which the transport may wait.
    pub until_ns: u64,
    pub unmatched: &'a mut UnmatchedTorques,
}

impl AnswerWait<'_> {
    /// Sorts `answer` by the rule: the answer to this cycle, or counted and `None`.
    pub fn offer(&mut self, answer: Answer) -> Option<Answer> {
        self.unmatched.sort(self.seq, answer)
    }

    /// [`AnswerWait::offer`] of a torque the transport received just now.
    pub fn offer_received(&mut self, torque: Torque) -> Option<Answer> {
        self.offer(Answer {
            torque,
            seen_ns: now_ns(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn answer(answers: u64) -> Answer {
        Answer {
            torque: Torque {
                answers,
                ..Default::default()
            },
            seen_ns: 1,
        }
    }

    #[test]
    fn only_the_current_cycle_is_ready_older_is_stale_newer_is_from_the_future() {
        assert_eq!(AnswerMatch::of(5, 5), AnswerMatch::Ready);
        assert_eq!(AnswerMatch::of(4, 5), AnswerMatch::Stale);
        assert_eq!(AnswerMatch::of(0, u64::MAX), AnswerMatch::Stale);
        assert_eq!(AnswerMatch::of(6, 5), AnswerMatch::FromTheFuture);
        assert_eq!(AnswerMatch::of(u64::MAX, 0), AnswerMatch::FromTheFuture);
    }

    #[test]
    fn unmatched_torques_are_counted_by_kind_and_the_answer_passes() {
        let mut u = UnmatchedTorques::default();
        for answers in [3, 9, 1, 7] {
            assert_eq!(u.sort(5, answer(answers)), None, "answers {answers}");
        }
        assert_eq!(u.sort(5, answer(5)), Some(answer(5)));
        assert_eq!((u.stale.count, u.future.count), (2, 2));
        assert_eq!(u.stale.newest.map(|a| a.torque.answers), Some(3));
        assert_eq!(u.future.furthest, 9);
    }
}
