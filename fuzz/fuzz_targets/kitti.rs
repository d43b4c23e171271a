//! The KITTI and nuScenes binary parsers must never panic, on any bytes.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = albedo::io::kitti::parse(data);
    let _ = albedo::io::nuscenes::parse(data);
});
