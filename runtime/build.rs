//! Reads the versions of the pipeline's crates from the workspace's Cargo.lock, so that a
//! recording's `crates` metadata says what the binary was really built with.

fn main() {
    let lock = concat!(env!("CARGO_MANIFEST_DIR"), "/../Cargo.lock");
    println!("cargo:rerun-if-changed={lock}");
    let text = std::fs::read_to_string(lock).unwrap_or_default();
    let mut found = Vec::new();
    for name in ["iceoryx2", "mcap", "nalgebra", "core_affinity", "crossbeam"] {
        let needle = format!("name = \"{name}\"\nversion = \"");
        let v = text
            .find(&needle)
            .and_then(|i| text[i + needle.len()..].split('"').next())
            .unwrap_or("unknown");
        found.push(format!("{name} {v}"));
    }
    println!("cargo:rustc-env=SHAKETABLE_CRATES={}", found.join(", "));
}
