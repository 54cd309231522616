//! Writing and reading the report each process leaves at exit (JSON, to the file the
//! launcher names). Each role's report type lives with its process crate.

use serde::{Deserialize, Serialize};

/// Writes `report` as JSON to `path`.
pub fn write<T: Serialize>(path: &std::path::Path, report: &T) -> anyhow::Result<()> {
    let json = serde_json::to_string_pretty(report)?;
    std::fs::write(path, json)
        .map_err(|e| anyhow::anyhow!("cannot write report {}: {e}", path.display()))
}

/// Reads a report written by [`write`].
pub fn read<T: for<'de> Deserialize<'de>>(path: &std::path::Path) -> anyhow::Result<T> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| anyhow::anyhow!("cannot read report {}: {e}", path.display()))?;
    Ok(serde_json::from_str(&text)?)
}
