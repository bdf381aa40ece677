//! The message contract of a run, and nothing else: the payload layouts ([`messages`])
//! that cross shared memory between plant, controller and monitor, and the service names
//! and quality-of-service constants ([`services`]) they travel under. How the messages
//! are carried (iceoryx2 wiring, waits, schedules) is the `runtime` crate's business.
//! [`layout`] is the same contract in machine-readable form, for other languages, and
//! [`c_header`] the same as a C11 header. Each message is declared once
//! ([`message!`], [`declare`]); its layout, its C mirror and its field-by-field
//! little-endian form ([`codec`]) are generated from that declaration.
//!
//! The `iceoryx2` feature (on by default) marks the messages `ZeroCopySend`; without it
//! the contract builds with no transport at all.

pub mod c_header;
pub mod codec;
pub mod declare;
mod kinds;
pub mod layout;
pub mod messages;
pub mod services;

/// The marker [`message!`] implements, for the macro's use.
#[cfg(feature = "iceoryx2")]
#[doc(hidden)]
pub use iceoryx2::prelude::ZeroCopySend;

/// Version of the message contract: bumped whenever a payload's layout or meaning
/// changes. Every announcement carries it, and a process refuses a peer of another one.
pub const CONTRACT_VERSION: u32 = 5;

/// Joints a message can carry: enough for a 7-axis arm. Unused entries are zero.
pub const MAX_DOF: usize = 7;

/// A joint vector as carried in messages.
pub type Joints = [f64; MAX_DOF];
