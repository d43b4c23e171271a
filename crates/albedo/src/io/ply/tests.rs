use super::*;

/// A binary PLY of `n` vertices (float x y z, uchar tag, double w) and,
/// when asked, a face element after them.
fn binary_ply(n: usize, big: bool, faces: bool) -> Vec<u8> {
    let order = if big { "big" } else { "little" };
    let mut out = format!(
        "ply\nformat binary_{order}_endian 1.0\ncomment albedo_origin 1 2 3\n\
         element vertex {n}\nproperty float x\nproperty float y\nproperty float z\n\
         property uchar tag\nproperty double w\n{}end_header\n",
        if faces {
            "element face 1\nproperty list uchar int vertex_indices\n"
        } else {
            ""
        }
    )
    .into_bytes();
    for i in 0..n {
        let v = i as f32 * 0.001;
        for f in [v, -v, 2.0 * v] {
            out.extend(if big {
                f.to_be_bytes()
            } else {
                f.to_le_bytes()
            });
        }
        out.push((i % 251) as u8);
        let w = i as f64 * 1e-7;
        out.extend(if big {
            w.to_be_bytes()
        } else {
            w.to_le_bytes()
        });
    }
    if faces {
        out.push(3);
        for q in [0i32, 1, 2] {
            out.extend(if big {
                q.to_be_bytes()
            } else {
                q.to_le_bytes()
            });
        }
    }
    out
}

#[test]
fn a_binary_file_read_in_chunks_is_the_file_parsed_whole() {
    let dir = std::env::temp_dir().join(format!("albedo_ply_chunks_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    // More records than one chunk and more bytes than the header probe.
    let n = 3 * ROWS_PER_READ + 17;
    for (big, faces) in [(false, false), (true, false), (false, true)] {
        let bytes = binary_ply(n, big, faces);
        assert!(bytes.len() as u64 > HEADER_PROBE_BYTES);
        let path = dir.join(format!("c_{big}_{faces}.ply"));
        std::fs::write(&path, &bytes).expect("write");
        let whole = parse_with_notes(&bytes).expect("parse");
        let chunked = read_file(&path).expect("read");
        assert!(chunkable(&bytes, bytes.len() as u64).is_some());
        assert_eq!(chunked.0, whole.0, "big {big} faces {faces}");
        assert_eq!(chunked.1, whole.1);
        assert_eq!(chunked.0.len(), n);
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_short_binary_file_is_refused_by_the_whole_file_parser_s_words() {
    let dir = std::env::temp_dir().join(format!("albedo_ply_short_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut bytes = binary_ply(1000, false, false);
    bytes.truncate(bytes.len() - 10);
    assert!(chunkable(&bytes, bytes.len() as u64).is_none());
    let path = dir.join("short.ply");
    std::fs::write(&path, &bytes).expect("write");
    let message = read_file(&path).expect_err("short").to_string();
    assert!(
        message.contains("header says 1000 vertices, data holds 999"),
        "{message}"
    );
    assert!(message.contains("short.ply"), "{message}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn faces_before_vertices_are_skipped_in_binary() {
    let mut bytes = b"ply\nformat binary_little_endian 1.0\nelement face 1\nproperty list uchar int vertex_indices\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n".to_vec();
    bytes.push(3);
    for v in [0i32, 1, 2] {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    for v in [1.0f32, 2.0, 3.0] {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    let c = parse(&bytes).unwrap();
    assert_eq!((c.x[0], c.y[0], c.z[0]), (1.0, 2.0, 3.0));
}

/// Found by `cargo fuzz run ply`: a huge count of empty records hung the reader.
#[test]
fn regression_fuzz_huge_empty_element() {
    let bytes = b"ply\nformat binary_little_endian 1.0\nelement junk 1000000000000000000\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0\0\0\0\0\0\0\0\0";
    let c = parse(bytes).unwrap();
    assert_eq!(c.len(), 1);
}

/// Found by `cargo fuzz run ply`: faces whose lists run past the end.
#[test]
fn regression_fuzz_faces_past_the_end() {
    let bytes = b"ply\nformat binary_little_endian 1.0\nelement face 2\nproperty list uchar int vi\nelement vertex 0\nproperty double x\nproperty double y\nproperty double z\nend_header\n\x03";
    assert!(parse(bytes).unwrap_err().0.contains("truncated data"));
}

#[test]
fn faces_are_reported_not_dropped_silently() {
    let bytes = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
    let (c, notes) = parse_with_notes(bytes).unwrap();
    assert_eq!(c.len(), 3);
    assert_eq!(
        notes,
        vec!["1 'face' records (not points) are not read".to_string()]
    );
}

#[test]
fn face_only_ply_is_an_error() {
    let bytes = b"ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n3 0 1 2\n";
    let e = parse(bytes).unwrap_err();
    assert!(e.0.contains("no vertex element"), "{e}");
}

#[test]
fn short_data_names_both_counts() {
    let bytes = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n4 5 6\n";
    assert_eq!(
        parse(bytes).unwrap_err().0,
        "header says 3 vertices, data holds 2"
    );
}
