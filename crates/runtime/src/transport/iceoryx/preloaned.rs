//! A publisher whose next sample is loaned before it is needed.

use crate::link::{self, Pub};
use anyhow::{Result, anyhow};
use iceoryx2::prelude::*;
use iceoryx2::sample_mut_uninit::SampleMutUninit;
use std::mem::MaybeUninit;

/// A publisher whose next sample can be loaned ahead of time, off the critical path, so
/// that sending is only the write and the send.
pub struct PreloanedPublisher<T: link::Message, S: Service> {
    publisher: Pub<T, S>,
    loaned: Option<SampleMutUninit<S, MaybeUninit<T>, ()>>,
}

impl<T: link::Message, S: Service> PreloanedPublisher<T, S> {
    pub fn new(publisher: Pub<T, S>) -> Self {
        PreloanedPublisher {
            publisher,
            loaned: None,
        }
    }

    fn loan(&self) -> Result<SampleMutUninit<S, MaybeUninit<T>, ()>> {
        self.publisher
            .loan_uninit()
            .map_err(|e| anyhow!("cannot loan a {} sample: {e:?}", T::TOPIC.as_str()))
    }

    /// Loans the next sample now, if none is waiting.
    pub fn prepare(&mut self) -> Result<()> {
        if self.loaned.is_none() {
            self.loaned = Some(self.loan()?);
        }
        Ok(())
    }

    pub fn send(&mut self, message: T) -> Result<()> {
        let sample = match self.loaned.take() {
            Some(sample) => sample,
            None => self.loan()?,
        };
        sample
            .write_payload(message)
            .send()
            .map_err(|e| anyhow!("cannot send {}: {e:?}", T::TOPIC.as_str()))?;
        Ok(())
    }
}
