//! The monitoring streams (truth from the plant, telemetry from the controller) as their
//! ends see them: one message per sample, sent at once (real time), or up to
//! [`BATCH`] cycles to a sample (lockstep), which the monitor then pays one receive for
//! instead of one per cycle. The run's delivery decides ([`Link::monitor_batch`]).

use crate::link::{Link, Message, Pub, Sub, publish, receive_with};
use anyhow::Result;
use iceoryx2::prelude::*;
use ipc_types::messages::{BATCH, Batch};

/// A sender's end of a monitoring stream.
pub struct Outgoing<T: Message + Default, S: Service>
where
    Batch<T>: Message,
{
    way: Way<T, S>,
}

enum Way<T: Message, S: Service>
where
    Batch<T>: Message,
{
    Each(Pub<T, S>),
    Batched {
        publisher: Pub<Batch<T>, S>,
        pending: Box<Batch<T>>,
    },
}

impl<T: Message + Default, S: Service> Outgoing<T, S>
where
    Batch<T>: Message,
{
    pub fn open(link: &Link<S>) -> Result<Self> {
        let way = if link.monitor_batch() > 1 {
            Way::Batched {
                publisher: link.publisher()?,
                pending: Box::default(),
            }
        } else {
            Way::Each(link.publisher()?)
        };
        Ok(Outgoing { way })
    }

    /// Sends `message` now, or adds it to the batch and sends the batch when it is full.
    #[inline]
    pub fn send(&mut self, message: &T) -> Result<()> {
        match &mut self.way {
            Way::Each(publisher) => publish(publisher, *message),
            Way::Batched { pending, .. } => {
                if pending.push(*message) {
                    self.flush()
                } else {
                    Ok(())
                }
            }
        }
    }

    /// Sends what the batch holds, if anything: at the end of a run, before saying so.
    pub fn flush(&mut self) -> Result<()> {
        let Way::Batched { publisher, pending } = &mut self.way else {
            return Ok(());
        };
        if pending.is_empty() {
            return Ok(());
        }
        publish(publisher, **pending)?;
        pending.clear();
        Ok(())
    }

    /// Cycles a batch holds at most (1: sent one by one).
    pub fn batch(&self) -> usize {
        match self.way {
            Way::Each(_) => 1,
            Way::Batched { .. } => BATCH,
        }
    }
}

/// A sender that ends without saying so (an error, a signal) still sends what it holds:
/// the monitor records those cycles rather than report them lost.
impl<T: Message + Default, S: Service> Drop for Outgoing<T, S>
where
    Batch<T>: Message,
{
    fn drop(&mut self) {
        let _ = self.flush();
    }
}

/// A receiver's end of a monitoring stream: the one-by-one topic, the batch topic, or
/// both (telemetry in lockstep: the built-in controller batches, another may not).
pub struct Incoming<T: Message, S: Service>
where
    Batch<T>: Message,
{
    each: Option<Sub<T, S>>,
    batched: Option<Sub<Batch<T>, S>>,
}

impl<T: Message, S: Service> Incoming<T, S>
where
    Batch<T>: Message,
{
    /// Subscribes to what a sender of this run's mode sends: the batch topic when the run
    /// batches (and the one-by-one topic too if `each_too`), else the one-by-one topic.
    pub fn open(link: &Link<S>, buffer: usize, each_too: bool) -> Result<Self> {
        let batched = link.monitor_batch() > 1;
        Ok(Incoming {
            each: if !batched || each_too {
                Some(link.subscriber(buffer)?)
            } else {
                None
            },
            batched: if batched {
                Some(link.subscriber((buffer / BATCH).max(1))?)
            } else {
                None
            },
        })
    }

    /// Hands every queued message to `take`, where it lies in shared memory, in the
    /// order sent; the number of messages.
    pub fn drain(&self, mut take: impl FnMut(&T)) -> Result<u64> {
        let mut n = 0;
        if let Some(batches) = &self.batched {
            while receive_with(batches, |b| {
                for m in b.items() {
                    take(m);
                    n += 1;
                }
            })? {}
        }
        if let Some(each) = &self.each {
            while receive_with(each, |m| take(m))? {
                n += 1;
            }
        }
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::{Delivery, Local};
    use ipc_types::messages::{Process, Telemetry, Truth};

    fn truth(seq: u64) -> Truth {
        Truth {
            seq,
            ..Truth::default()
        }
    }

    fn seqs(incoming: &Incoming<Truth, Local>) -> Vec<u64> {
        let mut seen = Vec::new();
        incoming.drain(|t| seen.push(t.seq)).unwrap();
        seen
    }

    /// Lockstep sends full batches as they fill, the rest on a flush, and what is left
    /// when the sender is dropped; every message arrives once, in order.
    #[test]
    fn lockstep_sends_batches_when_full_on_flush_and_on_drop() -> Result<()> {
        let run = format!("t-batch-{}", std::process::id());
        let link = Link::<Local>::open_as(&run, Process::Plant, Delivery::Lossless)?;
        let incoming = Incoming::<Truth, Local>::open(&link, 1024, false)?;
        let mut outgoing = Outgoing::<Truth, Local>::open(&link)?;
        assert_eq!(outgoing.batch(), BATCH);
        let n = 2 * BATCH as u64 + 5;
        for k in 0..n {
            outgoing.send(&truth(k))?;
        }
        assert_eq!(seqs(&incoming), (0..2 * BATCH as u64).collect::<Vec<_>>());
        outgoing.flush()?;
        outgoing.flush()?; // nothing left: sends nothing
        assert_eq!(seqs(&incoming), (2 * BATCH as u64..n).collect::<Vec<_>>());
        outgoing.send(&truth(n))?;
        drop(outgoing);
        assert_eq!(seqs(&incoming), [n]);
        Ok(())
    }

    /// Real time sends each message at once, on the one-by-one topic.
    #[test]
    fn real_time_sends_each_message_at_once() -> Result<()> {
        let run = format!("t-each-{}", std::process::id());
        let link = Link::<Local>::open_as(&run, Process::Plant, Delivery::DropWhenFull)?;
        let incoming = Incoming::<Truth, Local>::open(&link, 1024, false)?;
        let mut outgoing = Outgoing::<Truth, Local>::open(&link)?;
        assert_eq!(outgoing.batch(), 1);
        outgoing.send(&truth(7))?;
        assert_eq!(seqs(&incoming), [7]);
        Ok(())
    }

    /// A lockstep receiver that also takes one-by-one telemetry (a foreign controller's)
    /// gets both.
    #[test]
    fn a_lockstep_receiver_takes_batches_and_single_messages() -> Result<()> {
        let run = format!("t-both-{}", std::process::id());
        let link = Link::<Local>::open_as(&run, Process::Monitor, Delivery::Lossless)?;
        let incoming = Incoming::<Telemetry, Local>::open(&link, 1024, true)?;
        let single: Pub<Telemetry, Local> = link.publisher()?;
        publish(
            &single,
            Telemetry {
                seq: 3,
                ..Telemetry::default()
            },
        )?;
        let mut batched = Outgoing::<Telemetry, Local>::open(&link)?;
        batched.send(&Telemetry {
            seq: 4,
            ..Telemetry::default()
        })?;
        batched.flush()?;
        let mut seen = Vec::new();
        assert_eq!(incoming.drain(|m| seen.push(m.seq))?, 2);
        seen.sort();
        assert_eq!(seen, [3, 4]);
        Ok(())
    }
}
