//! The `shaketable` command and the process binaries from the outside, and the margin code
//! against a closed form, one binary (`cargo test --release -p shaketable --test commands
//! <module>::`).

mod cli;
mod layers;
mod margins_closed_form;
mod process_cli;
mod psd;
mod spectrum;
