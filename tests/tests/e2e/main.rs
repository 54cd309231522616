//! The end-to-end tests, one binary: the closed loop of the libraries, and the real binaries
//! over real shared memory (each module was a test binary of its own; one link instead of
//! nineteen). Run one module with `cargo test --release -p shaketable-tests --test e2e
//! <module>::`.

mod broadband;
mod closed_loop;
mod contract;
mod during_sine;
mod foxglove_layout;
mod hil_link;
mod hil_netns;
mod hil_relay;
mod injected_faults;
mod iterate;
mod late_controller;
mod latency;
mod layering;
mod live_view;
mod margins;
mod new_mode;
mod no_mode;
mod pipeline;
mod protocol_version;
mod qualification;
mod random_vibration;
mod recording;
mod remote;
mod report;
mod reproduce;
mod retracking;
mod soak;
mod stalls;
mod sweep_control;
