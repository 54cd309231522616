//! The hardware-in-the-loop wire contract: what a far end (an I/O box, a real-time target
//! running the plant) exchanges with the host over a datagram link, one Sensor packet
//! and one Drive packet per cycle. [`layout`] describes every byte as data (the C header,
//! the contract document and the ROS 2 package under `contract/` are generated from it),
//! [`packet`] encodes and checks a datagram, [`link`] is the receiver's bookkeeping.

pub mod layout;
pub mod link;
pub mod packet;

#[cfg(test)]
mod tests;

pub use link::{Arrival, ErrorBucket, LinkCounters, SequenceTracker};
pub use packet::{Packet, PacketError, PacketHeader, Payload, decode, encode};
