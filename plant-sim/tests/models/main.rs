//! The plant models against closed forms and the paper's numbers, one binary (run one module
//! with `cargo test --release -p plant-sim --test models <module>::`).

mod eq12_linearisation;
mod hydraulic_integration;
mod sampled_response;
mod tf_eq35;
