//! Time-history files for a `file` reference: one value per line, or a PEER NGA `.AT2`
//! record (four header lines — title, event, units, `NPTS=…, DT=… SEC` — then the samples,
//! several per line), read when the run is configured, never in the loop.

/// Standard gravity, m/s² (an `.AT2` record is in g).
pub const G_M_S2: f64 = 9.80665;

/// A loaded record.
#[derive(Debug, Clone, PartialEq)]
pub struct History {
    /// The samples, in the file's unit.
    pub samples: Vec<f64>,
    /// The file's own sample interval (an `.AT2` header's DT), s.
    pub dt_s: Option<f64>,
    /// The file's unit in m/s² (9.80665 for an `.AT2` record in g; 1 for a plain file).
    pub unit_m_s2: f64,
}

/// Reads `text`: an `.AT2` record if its header has `NPTS=` and `DT=`, else one value per
/// line. Errors name the line.
pub fn parse(text: &str) -> Result<History, String> {
    let header = text.lines().take(4).position(|l| {
        let u = l.to_ascii_uppercase();
        u.contains("NPTS") && u.contains("DT")
    });
    match header {
        Some(i) => parse_at2(text, i),
        None => Ok(History {
            samples: parse_column(text)?,
            dt_s: None,
            unit_m_s2: 1.0,
        }),
    }
}

/// One number per line, blank lines ignored.
pub fn parse_column(text: &str) -> Result<Vec<f64>, String> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| number(l.trim(), i))
        .collect()
}

fn number(s: &str, line: usize) -> Result<f64, String> {
    let v: f64 = s
        .parse()
        .map_err(|e| format!("line {}: {e}: {s:?}", line + 1))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("line {}: not finite", line + 1))
    }
}

/// The value after `key=` in `line` (e.g. `NPTS=  1559, DT= .02000 SEC`).
fn field(line: &str, key: &str) -> Option<f64> {
    let u = line.to_ascii_uppercase();
    let at = u.find(key)? + key.len();
    let rest = u[at..].trim_start().strip_prefix('=')?.trim_start();
    let end = rest
        .find(|c: char| !(c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'E')))
        .unwrap_or(rest.len());
    rest[..end].parse().ok()
}

fn parse_at2(text: &str, header: usize) -> Result<History, String> {
    let lines: Vec<&str> = text.lines().collect();
    let h = lines[header];
    let npts = field(h, "NPTS").ok_or(format!("line {}: no NPTS= value", header + 1))?;
    let dt = field(h, "DT").ok_or(format!("line {}: no DT= value", header + 1))?;
    if !(dt.is_finite() && dt > 0.0) {
        return Err(format!("line {}: DT {dt} must be > 0", header + 1));
    }
    let units = lines[..header].join(" ").to_ascii_uppercase();
    let unit_m_s2 = if units.contains("(G)") || units.contains("UNITS OF G") {
        G_M_S2
    } else {
        return Err(
            "the header gives no unit this reader knows (expected g: \"(g)\" or \
                    \"UNITS OF G\")"
                .into(),
        );
    };
    let mut samples = Vec::with_capacity(npts.max(0.0) as usize);
    for (i, l) in lines.iter().enumerate().skip(header + 1) {
        for s in l.split_whitespace() {
            samples.push(number(s, i)?);
        }
    }
    if samples.len() as f64 != npts {
        return Err(format!(
            "the header says NPTS = {npts}, the file holds {} samples",
            samples.len()
        ));
    }
    Ok(History {
        samples,
        dt_s: Some(dt),
        unit_m_s2,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_at2_record_equals_the_one_column_copy() {
        let at2 = parse(include_str!("../../data/elcentro_1940_ns.AT2")).unwrap();
        let column = parse_column(include_str!("../../data/elcentro_1940_ns_g.txt")).unwrap();
        assert_eq!(at2.samples.len(), 1559);
        assert_eq!(at2.dt_s, Some(0.02));
        assert_eq!(at2.unit_m_s2, G_M_S2);
        assert_eq!(at2.samples, column);
    }

    #[test]
    fn a_bad_header_or_a_short_record_is_named() {
        let head = "t\nev\nThe units are (g)\nNPTS=  3, DT= .01 SEC\n";
        let ok = parse(&format!("{head}0.1 0.2\n0.3\n")).unwrap();
        assert_eq!((ok.samples, ok.dt_s), (vec![0.1, 0.2, 0.3], Some(0.01)));
        let e = parse(&format!("{head}0.1 0.2\n")).unwrap_err();
        assert!(e.contains("NPTS = 3") && e.contains("2 samples"), "{e}");
        let e = parse(&format!("{head}0.1 x 0.3\n")).unwrap_err();
        assert!(e.contains("line 5"), "{e}");
        let e = parse("t\nev\nunits cm/s2\nNPTS= 1, DT= .01\n0.1\n").unwrap_err();
        assert!(e.contains("unit"), "{e}");
        let plain = parse("0.5\n\n-0.25\n").unwrap();
        assert_eq!((plain.samples, plain.dt_s), (vec![0.5, -0.25], None));
    }
}
