//! What the three processes agree on: message layouts ([`messages`]), service names and
//! QoS ([`services`]), and the one piece of iceoryx2 wiring they all use ([`link`]):
//! node setup, ports, start-up handshake, wait strategies and dead-peer detection.
//! [`clock`] and [`realtime`] hold the timing primitives, [`timing`] the cycle accounting
//! that the plant and the monitor both report.

pub mod cli;
pub mod clock;
pub mod link;
pub mod messages;
pub mod realtime;
pub mod services;
pub mod timing;
pub mod wait;

/// Joints a message can carry: enough for a 7-axis arm. Unused entries are zero.
pub const MAX_DOF: usize = 7;

/// A joint vector as carried in messages.
pub type Joints = [f64; MAX_DOF];
