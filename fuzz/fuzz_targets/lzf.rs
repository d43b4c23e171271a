//! LZF: decompression of any bytes never panics, and compress/decompress round-trips.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = albedo::io::lzf::decompress(data, data.len() * 4);
    let packed = albedo::io::lzf::compress(data);
    assert_eq!(albedo::io::lzf::decompress(&packed, data.len()).as_deref(), Ok(data));
});
