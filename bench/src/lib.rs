//! Operating the bench: the run configuration and its presets, launching and supervising the
//! process set, the reference simulation that lockstep equals, run summaries, recordings
//! (`info`, `replay --verify`) and the machine's wake-up floor.
//!
//! | module | what |
//! |---|---|
//! | [`config`] | the run configuration, presets, layering of a file onto a base |
//! | [`launcher`], [`supervise`] | start the declared process graph, stop it on any death, trip or signal |
//! | [`sim`] | the three libraries in one thread, no IPC |
//! | [`summary`] | what a run reports |
//! | [`replay`] | what a recording holds; verify it bit for bit |
//! | [`jitter`] | the machine's wake-up jitter (cyclictest's figure) |

pub mod config;
pub mod far_end;
pub mod jitter;
pub mod launcher;
pub mod replay;
pub mod sim;
pub mod summary;
pub mod supervise;
