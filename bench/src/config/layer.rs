//! Layered configuration: a file is merged onto a base, as a lab expects.
//!
//! The base is the default bench, or the preset the file names (`preset = "hydraulic"`,
//! top level), or the one `--preset` names. The file's tables are merged onto the base's
//! key by key; an array (`detector.modes`, `plant.schedule`, `plant.faults`,
//! `detector.search`, …) replaces the base's whole; a tagged table (one with a `kind`
//! key, `[controller.reference]`) replaces the base's whole when its `kind` differs, and
//! is merged key by key when it is the same or absent. So restating a default changes
//! nothing, and one key changes one key.

use serde::{Deserialize, Serialize};

/// A built-in starting point of a configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// Eq 35's plant, a 40 Hz 3 m/s² sine, two tracked modes (the default bench).
    #[default]
    PaperEq35,
    /// The section 2 hydraulic model, a TVC loop tuned for bandwidth that only the adaptive
    /// notch makes stable, one tracked mode.
    Hydraulic,
    /// The same table with a displacement loop at ~2 Hz, stable without notches.
    HydraulicGentle,
}

impl Preset {
    /// Every preset, in the order `--help` lists them.
    pub const ALL: [Preset; 3] = [
        Preset::PaperEq35,
        Preset::Hydraulic,
        Preset::HydraulicGentle,
    ];

    /// The name a file or `--preset` gives it.
    pub const fn name(self) -> &'static str {
        match self {
            Preset::PaperEq35 => "paper-eq35",
            Preset::Hydraulic => "hydraulic",
            Preset::HydraulicGentle => "hydraulic-gentle",
        }
    }

    /// The preset called `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }
}

impl std::fmt::Display for Preset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Merges `layer` onto `base` in place (see the module doc).
pub fn merge(base: &mut toml::Table, layer: toml::Table) {
    for (key, value) in layer {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(l)) => {
                let kind_changes = matches!(
                    (b.get("kind"), l.get("kind")),
                    (Some(bk), Some(lk)) if bk != lk
                );
                if kind_changes {
                    *b = l;
                } else {
                    merge(b, l);
                }
            }
            (_, v) => {
                base.insert(key, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> toml::Table {
        text.parse().unwrap()
    }

    #[test]
    fn tables_merge_by_key_arrays_and_changed_kinds_replace() {
        let mut base = table(
            "a = 1\n[t]\nx = 1\ny = 2\n[r]\nkind = \"sine\"\nf = 40.0\namp = 3.0\n\
             [[m]]\nf = 1\n[[m]]\nf = 2\n",
        );
        merge(
            &mut base,
            table("[t]\ny = 5\n[r]\namp = 1.0\n[[m]]\nf = 9\n"),
        );
        assert_eq!(
            base,
            table(
                "a = 1\n[t]\nx = 1\ny = 5\n[r]\nkind = \"sine\"\nf = 40.0\namp = 1.0\n\
                 [[m]]\nf = 9\n"
            )
        );
        merge(&mut base, table("[r]\nkind = \"sweep\"\nlo = 10.0\n"));
        assert_eq!(
            base["r"],
            toml::Value::Table(table("kind = \"sweep\"\nlo = 10.0\n"))
        );
        // The same kind restated merges.
        merge(&mut base, table("[r]\nkind = \"sweep\"\nhi = 99.0\n"));
        assert_eq!(
            base["r"],
            toml::Value::Table(table("kind = \"sweep\"\nlo = 10.0\nhi = 99.0\n"))
        );
    }

    #[test]
    fn every_preset_has_a_name_that_finds_it() {
        for p in Preset::ALL {
            assert_eq!(Preset::from_name(p.name()), Some(p));
            let v = clap::ValueEnum::to_possible_value(&p).unwrap();
            assert_eq!(v.get_name(), p.name());
        }
        assert_eq!(Preset::from_name("eq35"), None);
    }
}
