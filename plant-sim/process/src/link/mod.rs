//! The hardware-in-the-loop link: the wire contract of `protocol::wire` over UDP. [`bridge`]
//! is the host's end (the plant's role on this host), [`far_end`] the emulator serving runs
//! at the other end, [`udp`] what both share.

pub mod bridge;
mod cycle;
pub mod far_end;
pub mod udp;

pub use bridge::{HostLink, LinkRead, LinkReport};
