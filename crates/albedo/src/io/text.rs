//! Number parsing shared by the ascii readers (PLY, PCD, CSV).

use crate::cloud::{FieldData, ScalarType};

/// Whitespace-separated tokens, with a way to skip the rest of a line.
pub(crate) struct Tokens<'a> {
    text: &'a str,
    pos: usize,
}

impl<'a> Tokens<'a> {
    pub fn new(text: &'a str) -> Self {
        Tokens { text, pos: 0 }
    }

    /// Skips to the start of the next non-empty line; false at the end.
    pub fn skip_line(&mut self) -> bool {
        let rest = &self.text[self.pos..];
        let start = rest.len() - rest.trim_start().len();
        let rest = &rest[start..];
        if rest.is_empty() {
            self.pos = self.text.len();
            return false;
        }
        match rest.find('\n') {
            Some(n) => self.pos += start + n + 1,
            None => self.pos = self.text.len(),
        }
        true
    }
}

impl<'a> Iterator for Tokens<'a> {
    type Item = &'a str;

    fn next(&mut self) -> Option<&'a str> {
        let bytes = self.text.as_bytes();
        let mut i = self.pos;
        while i < bytes.len() && bytes[i].is_ascii_whitespace() {
            i += 1;
        }
        if i == bytes.len() {
            self.pos = i;
            return None;
        }
        let start = i;
        while i < bytes.len() && !bytes[i].is_ascii_whitespace() {
            i += 1;
        }
        self.pos = i;
        Some(&self.text[start..i])
    }
}

/// Parses a float, accepting `nan`, `inf` and `-inf` in any case.
pub(crate) fn parse_f64(tok: &str) -> Option<f64> {
    tok.parse::<f64>()
        .ok()
        .or_else(|| match tok.to_ascii_lowercase().as_str() {
            "nan" | "-nan" | "+nan" => Some(f64::NAN),
            "inf" | "+inf" | "infinity" => Some(f64::INFINITY),
            "-inf" | "-infinity" => Some(f64::NEG_INFINITY),
            _ => None,
        })
}

/// Parses one token into a column of the given type.
pub(crate) fn parse_value(tok: &str, ty: ScalarType, col: &mut FieldData) -> Result<(), String> {
    if ty.is_float() {
        let v = parse_f64(tok).ok_or_else(|| format!("'{tok}' is not a number"))?;
        col.push_f64(v);
        return Ok(());
    }
    // Integers: exact through i64/u64, but tolerate "3.0" written by some tools.
    if let Ok(v) = tok.parse::<i64>() {
        col.push_f64(v as f64);
        return match ty {
            ScalarType::I64 => {
                if let FieldData::I64(c) = col {
                    if let Some(last) = c.last_mut() {
                        *last = v;
                    }
                }
                Ok(())
            }
            _ => Ok(()),
        };
    }
    if let Ok(v) = tok.parse::<u64>() {
        if let FieldData::U64(c) = col {
            c.push(v);
            return Ok(());
        }
    }
    match tok.parse::<f64>() {
        Ok(v) if v.is_finite() && v.fract() == 0.0 => {
            col.push_f64(v);
            Ok(())
        }
        _ => Err(format!("'{tok}' is not an integer")),
    }
}
