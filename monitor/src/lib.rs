//! Off-loop views of a running bench.
//!
//! On the target, the monitor process ([`process`]) reads what the recorder reads and
//! serves it: as a live line on the launcher's terminal ([`console`]), to Foxglove clients over the Foxglove WebSocket protocol ([`live`]) and to a
//! host over Zenoh ([`remote`]). On the host, [`host`] records the target's run into the
//! same MCAP file a local recorder writes, serves it to Foxglove, and stops it.
//! Nothing here is on the loop: see [`process`] for how the loop is kept out of reach.

pub mod config;
pub mod console;
pub mod host;
pub mod live;
pub mod process;
pub mod remote;

pub use config::MonitorConfig;
