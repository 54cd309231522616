//! Analysing runs: reports and figures of recordings, the paper's reproduction, loop
//! margins, iterative replication of a record, and the latency report. Each runs the bench
//! through [`shaketable_bench`] and reads what it recorded.
//!
//! | module | what |
//! |---|---|
//! | [`report`] | the figures of any recording and `index.html` |
//! | [`reproduce`] | the paper's section 5 through the process set, `REPRODUCTION.md` |
//! | [`margins`] | gain/phase margins and bandwidths, linearised and measured |
//! | [`iterate`] | time-waveform replication of a time-history reference |
//! | [`response_spectrum`] | `shaketable spectrum`: the response spectrum of a motion |
//! | [`random_psd`] | `shaketable psd`: a random test's control PSD judged against its target |
//! | [`latency`] | per-hop latency against an iceoryx2 ping-pong floor |
//! | [`spectral`] | FFT, windows, Welch: the spectral estimates the others share |
//! | [`plot`] | the plotting pieces the figures share |

pub mod iterate;
pub mod latency;
pub mod margins;
pub mod plot;
pub mod random_psd;
pub mod report;
pub mod reproduce;
pub mod response_spectrum;
pub mod spectral;
