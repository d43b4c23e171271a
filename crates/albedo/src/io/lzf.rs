//! LZF (liblzf's format), as used by PCD `binary_compressed`.

use crate::bail_format;
use crate::error::FormatError;

/// Decompresses `input` into exactly `expected` bytes.
pub fn decompress(input: &[u8], expected: usize) -> Result<Vec<u8>, FormatError> {
    let mut out = Vec::with_capacity(expected);
    let mut i = 0;
    while i < input.len() {
        let ctrl = input[i] as usize;
        i += 1;
        if ctrl < 32 {
            // A literal run of ctrl + 1 bytes.
            let len = ctrl + 1;
            let Some(lit) = input.get(i..i + len) else {
                bail_format!("compressed data ends inside a literal run");
            };
            if out.len() + len > expected {
                bail_format!("compressed data expands past the {expected} bytes the header gives");
            }
            out.extend_from_slice(lit);
            i += len;
        } else {
            // A back reference.
            let mut len = ctrl >> 5;
            if len == 7 {
                let Some(&extra) = input.get(i) else {
                    bail_format!("compressed data ends inside a back reference");
                };
                len += extra as usize;
                i += 1;
            }
            len += 2;
            let Some(&low) = input.get(i) else {
                bail_format!("compressed data ends inside a back reference");
            };
            i += 1;
            let distance = ((ctrl & 0x1f) << 8) + low as usize + 1;
            if distance > out.len() {
                bail_format!("compressed data refers before its start");
            }
            if out.len() + len > expected {
                bail_format!("compressed data expands past the {expected} bytes the header gives");
            }
            let start = out.len() - distance;
            // Overlapping copies repeat bytes, so copy one at a time.
            for k in 0..len {
                let b = out[start + k];
                out.push(b);
            }
        }
    }
    if out.len() != expected {
        bail_format!(
            "compressed data expands to {} bytes, the header gives {expected}",
            out.len()
        );
    }
    Ok(out)
}

const HASH_LOG: u32 = 14;
const MAX_OFF: usize = 1 << 13;
const MAX_REF: usize = (1 << 8) + (1 << 3);
const MAX_LIT: usize = 1 << 5;

/// Compresses `input`; the output always decompresses with [`decompress`].
pub fn compress(input: &[u8]) -> Vec<u8> {
    let n = input.len();
    let mut out = Vec::with_capacity(n / 2 + 16);
    let mut table = vec![0usize; 1 << HASH_LOG];
    let hash = |p: usize| -> usize {
        let v = ((input[p] as u32) << 16) | ((input[p + 1] as u32) << 8) | input[p + 2] as u32;
        (v.wrapping_mul(2654435761) >> (32 - HASH_LOG)) as usize
    };
    let mut lit_start = 0;
    let mut i = 0;
    let flush_literals = |out: &mut Vec<u8>, from: usize, to: usize| {
        let mut s = from;
        while s < to {
            let len = (to - s).min(MAX_LIT);
            out.push((len - 1) as u8);
            out.extend_from_slice(&input[s..s + len]);
            s += len;
        }
    };
    while i + 2 < n {
        let h = hash(i);
        let candidate = table[h];
        table[h] = i + 1; // 0 means empty
        if candidate > 0 {
            let r = candidate - 1;
            let off = i - r - 1;
            if r < i && off < MAX_OFF && input[r..r + 3] == input[i..i + 3] {
                let max_len = (n - i).min(MAX_REF);
                let mut len = 3;
                while len < max_len && input[r + len] == input[i + len] {
                    len += 1;
                }
                flush_literals(&mut out, lit_start, i);
                let l = len - 2;
                if l < 7 {
                    out.push(((l << 5) | (off >> 8)) as u8);
                } else {
                    out.push(((7 << 5) | (off >> 8)) as u8);
                    out.push((l - 7) as u8);
                }
                out.push((off & 0xff) as u8);
                i += len;
                lit_start = i;
                continue;
            }
        }
        i += 1;
    }
    flush_literals(&mut out, lit_start, n);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn round_trip(data in proptest::collection::vec(0u8..4, 0..5000)) {
            let c = compress(&data);
            prop_assert_eq!(decompress(&c, data.len()).unwrap(), data);
        }
    }

    #[test]
    fn repetitive_data_shrinks() {
        let data = vec![7u8; 100_000];
        let c = compress(&data);
        assert!(c.len() < 2000, "{}", c.len());
        assert_eq!(decompress(&c, data.len()).unwrap(), data);
    }

    #[test]
    fn wrong_size_is_an_error() {
        let c = compress(b"hello hello hello");
        assert!(decompress(&c, 5).is_err());
        assert!(decompress(&c, 100).is_err());
    }
}
