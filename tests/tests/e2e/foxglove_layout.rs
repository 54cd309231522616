//! The Foxglove layout `foxglove/shaketable.json`: the panels it places are the panels it
//! configures, and every message path names a recorded channel and a field of that
//! channel's schema (the ros2msg text the recorder writes; nested types followed, array
//! indices in range, plotted fields numeric), so a recording opens with every plot filled.

use std::collections::{BTreeMap, BTreeSet};

use protocol::services::Topic;
use recorder::schema::schema;
use recorder::writer::channel_name;

const LAYOUT: &str = include_str!("../../../foxglove/shaketable.json");

/// One field: its base type and, for a fixed array, its length.
#[derive(Debug)]
struct Field {
    base: String,
    len: Option<usize>,
}

/// The fields of every message type of a ros2msg schema ("" is the channel's own type).
fn types(text: &str) -> BTreeMap<String, BTreeMap<String, Field>> {
    let mut out: BTreeMap<String, BTreeMap<String, Field>> = BTreeMap::new();
    let mut current = String::new();
    for line in text.lines().map(str::trim) {
        if line.is_empty() || line.starts_with("====") {
            continue;
        }
        if let Some(name) = line.strip_prefix("MSG: ") {
            current = name.to_owned();
            continue;
        }
        let mut words = line.split_whitespace();
        let (ty, name) = (words.next().unwrap(), words.next().unwrap());
        let (base, len) = match ty.split_once('[') {
            Some((b, n)) => (b, Some(n.trim_end_matches(']').parse().unwrap())),
            None => (ty, None),
        };
        out.entry(current.clone()).or_default().insert(
            name.to_owned(),
            Field {
                base: base.to_owned(),
                len,
            },
        );
    }
    out
}

/// Checks `path` (`/topic.field[i].field…`) against the recorded schemas.
fn check_path(path: &str) -> Result<(), String> {
    let (topic, rest) = path.split_once('.').ok_or(format!("{path}: no field"))?;
    let t = Topic::RECORDED
        .iter()
        .find(|t| channel_name(**t) == topic)
        .ok_or(format!("{path}: {topic} is not a recorded channel"))?;
    let types = types(&schema(*t).1);
    let mut current = String::new();
    let mut segments = rest.split('.').peekable();
    while let Some(segment) = segments.next() {
        let (name, index) = match segment.split_once('[') {
            Some((n, i)) => (
                n,
                Some(
                    i.trim_end_matches(']')
                        .parse::<usize>()
                        .map_err(|e| format!("{path}: index {i}: {e}"))?,
                ),
            ),
            None => (segment, None),
        };
        let field = types
            .get(&current)
            .and_then(|f| f.get(name))
            .ok_or(format!("{path}: no field {name} in {topic}'s schema"))?;
        match (index, field.len) {
            (Some(i), Some(n)) if i >= n => return Err(format!("{path}: index {i} ≥ {n}")),
            (Some(_), None) => return Err(format!("{path}: {name} is not an array")),
            (None, Some(_)) if segments.peek().is_none() => {
                return Err(format!("{path}: {name} is an array, not a value"));
            }
            _ => {}
        }
        if segments.peek().is_none() {
            let numeric = [
                "float64", "float32", "uint64", "uint32", "uint8", "int64", "int32",
            ];
            if !numeric.contains(&field.base.as_str()) {
                return Err(format!("{path}: {} is not a number", field.base));
            }
        } else {
            current = field.base.clone();
        }
    }
    Ok(())
}

fn leaves(node: &serde_json::Value, out: &mut BTreeSet<String>) {
    match node {
        serde_json::Value::String(id) => {
            out.insert(id.clone());
        }
        serde_json::Value::Object(m) => {
            for key in ["first", "second"] {
                leaves(&m[key], out);
            }
        }
        other => panic!("a layout node that is neither a panel nor a split: {other}"),
    }
}

#[test]
fn every_panel_is_placed_and_every_path_names_a_recorded_field() {
    let _machine = shaketable_tests::procs::shared();
    let layout: serde_json::Value = serde_json::from_str(LAYOUT).unwrap();
    let panels = layout["configById"].as_object().unwrap();
    let mut placed = BTreeSet::new();
    leaves(&layout["layout"], &mut placed);
    let configured: BTreeSet<String> = panels.keys().cloned().collect();
    assert_eq!(placed, configured);
    let mut paths = 0;
    for (id, config) in panels {
        if id.starts_with("Plot!") {
            for p in config["paths"].as_array().unwrap() {
                check_path(p["value"].as_str().unwrap()).unwrap();
                paths += 1;
            }
        }
        if let Some(topic) = config.get("topicPath").and_then(|t| t.as_str()) {
            assert!(
                Topic::RECORDED.iter().any(|t| channel_name(*t) == topic),
                "{id}: {topic}"
            );
        }
    }
    assert!(paths >= 10, "{paths} paths");
}

#[test]
fn the_path_check_refuses_what_foxglove_could_not_plot() {
    let _machine = shaketable_tests::procs::shared();
    assert!(check_path("/drive.reference_m_s2").is_ok());
    assert!(check_path("/notch.set.centre_hz[3]").is_ok());
    assert!(check_path("/notch.set.sections[0].beta1").is_ok());
    assert!(check_path("/drive.no_such_field").is_err());
    assert!(check_path("/nothing.value").is_err());
    assert!(check_path("/notch.set.centre_hz[4]").is_err());
    assert!(check_path("/notch.set.centre_hz").is_err());
    assert!(check_path("/events.signal[0].x").is_err());
    assert!(check_path("/notch.set").is_err());
}
