//! CSV and ASCII XYZ.
//!
//! Reading: an optional header line of field names, separated by commas,
//! spaces or tabs. Without a header the columns are, by position,
//! `x y z intensity red green blue` (the paper's {X,Y,Z,I,R,G,B}), then
//! `field_7`, `field_8`, .... Empty values and `nan` are NaN. Integer columns
//! stay integers. Lines starting with `#` or `//` are comments.
//!
//! Writing: one header line, commas, full precision, `nan` for NaN.

use super::columns::{assemble, columns, write_rows, ColourLayout, RowEncoding};
use super::text::parse_f64;
use crate::bail_format;
use crate::cloud::{FieldData, PointCloud};
use crate::error::FormatError;
use std::io::{self, Write};

const POSITIONAL: [&str; 7] = ["x", "y", "z", "intensity", "red", "green", "blue"];

fn split<'a>(line: &'a str, comma: bool) -> Box<dyn Iterator<Item = &'a str> + 'a> {
    if comma {
        Box::new(line.split(',').map(str::trim))
    } else {
        Box::new(line.split_ascii_whitespace())
    }
}

fn is_comment(line: &str) -> bool {
    line.starts_with('#') || line.starts_with("//")
}

pub fn parse(bytes: &[u8]) -> Result<PointCloud, FormatError> {
    let Ok(text) = std::str::from_utf8(bytes) else {
        bail_format!("not a text file");
    };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !is_comment(l));
    let Some((_, first)) = lines.next() else {
        bail_format!("no data lines");
    };
    let comma = first.contains(',');
    let first_tokens: Vec<&str> = split(first, comma).collect();
    let is_header = first_tokens
        .iter()
        .any(|t| !t.is_empty() && parse_f64(t).is_none());
    let names: Vec<String> = if is_header {
        first_tokens
            .iter()
            .map(|t| t.trim_matches('"').to_string())
            .collect()
    } else {
        (0..first_tokens.len())
            .map(|i| {
                POSITIONAL
                    .get(i)
                    .map_or(format!("field_{i}"), |s| s.to_string())
            })
            .collect()
    };
    if names.len() < 3 {
        bail_format!("{} columns; need at least x, y and z", names.len());
    }
    let k = names.len();
    let mut values: Vec<Vec<f64>> = vec![Vec::new(); k];
    let mut integral = vec![true; k];
    let mut add_row = |line_no: usize, line: &str| -> Result<(), FormatError> {
        let mut count = 0;
        for (j, tok) in split(line, comma).enumerate() {
            if j >= k {
                count = j + 1;
                continue;
            }
            let v = if tok.is_empty() {
                f64::NAN
            } else {
                match parse_f64(tok) {
                    Some(v) => v,
                    None => bail_format!(
                        "line {line_no}: '{tok}' is not a number (column '{}')",
                        names[j]
                    ),
                }
            };
            if integral[j] && !(v.is_finite() && v.fract() == 0.0 && v.abs() < 9.0e15) {
                integral[j] = false;
            }
            values[j].push(v);
            count = j + 1;
        }
        if count != k {
            bail_format!(
                "line {line_no} has {count} values, the {} has {k}",
                if is_header { "header" } else { "first line" }
            );
        }
        Ok(())
    };
    if !is_header {
        add_row(1, first)?;
    }
    for (line_no, line) in lines {
        add_row(line_no, line)?;
    }
    let cols = names
        .into_iter()
        .zip(values)
        .zip(integral)
        .map(|((name, v), int)| {
            let data = column_type(&name, &v, int);
            (name, data)
        })
        .collect();
    assemble(cols)
}

/// The narrowest faithful type: integers stay integers (colour as u8/u16).
fn column_type(name: &str, v: &[f64], integral: bool) -> FieldData {
    if !integral || v.is_empty() || matches!(name, "x" | "y" | "z") {
        return FieldData::F64(v.to_vec());
    }
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let colour = matches!(name, "red" | "green" | "blue");
    if colour && lo >= 0.0 && hi <= 255.0 {
        FieldData::U8(v.iter().map(|&x| x as u8).collect())
    } else if (colour || name == "intensity") && lo >= 0.0 && hi <= 65535.0 {
        FieldData::U16(v.iter().map(|&x| x as u16).collect())
    } else if lo >= 0.0 && hi <= u32::MAX as f64 {
        FieldData::U32(v.iter().map(|&x| x as u32).collect())
    } else if lo >= i32::MIN as f64 && hi <= i32::MAX as f64 {
        FieldData::I32(v.iter().map(|&x| x as i32).collect())
    } else {
        FieldData::I64(v.iter().map(|&x| x as i64).collect())
    }
}

pub fn write<W: Write>(cloud: &PointCloud, w: &mut W) -> io::Result<Vec<String>> {
    let cols = columns(cloud, ColourLayout::Separate, true);
    let header: Vec<&str> = cols.iter().map(|c| c.name.as_str()).collect();
    writeln!(w, "{}", header.join(","))?;
    write_rows(&cols, cloud.len(), RowEncoding::Text(','), w)?;
    let mut lost = Vec::new();
    if cloud.origin.is_known() {
        lost.push("the sensor origin (CSV has no place for it; pass --origin when reading)".into());
    }
    Ok(lost)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headerless_columns_are_the_papers_xyzirgb() {
        let c = parse(b"1 2 3 100 10 20 30\n4 5 6 200 40 50 60\n").unwrap();
        assert_eq!(c.x, vec![1.0, 4.0]);
        assert_eq!(c.rgb.as_ref().unwrap().g, vec![20, 50]);
        assert_eq!(
            c.field("intensity").unwrap().data,
            FieldData::U16(vec![100, 200])
        );
    }

    #[test]
    fn header_with_tabs_and_missing_values() {
        let c = parse(b"x\ty\tz\tlabel\n1\t2\t3\t7\n4\t5\tnan\t8\n").unwrap();
        assert!(c.z[1].is_nan());
        assert_eq!(c.field("label").unwrap().data, FieldData::U32(vec![7, 8]));
        let c = parse(b"x,y,z,kd\n1,2,3,\n").unwrap();
        assert!(c.field("kd").unwrap().data.get_f64(0).is_nan());
    }

    #[test]
    fn ragged_line_is_an_error() {
        let e = parse(b"x,y,z\n1,2,3\n4,5\n").unwrap_err();
        assert_eq!(e.0, "line 3 has 2 values, the header has 3");
    }
}
