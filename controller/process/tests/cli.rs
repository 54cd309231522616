//! The controller binary starts only with a readable, valid config, and says what is wrong.

#[path = "../../../tests/process_cli.rs"]
mod process_cli;

#[test]
fn a_missing_config_is_a_clear_error() {
    process_cli::missing_config_is_named(env!("CARGO_BIN_EXE_controller"));
}

#[test]
fn a_config_without_the_top_level_keys_names_one() {
    process_cli::missing_key_is_named(env!("CARGO_BIN_EXE_controller"));
}
