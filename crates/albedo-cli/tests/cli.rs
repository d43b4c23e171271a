//! The real `albedo` binary: bad input gives exit 2, an error naming the file
//! and the problem, and no output; info and convert on shared data.

use std::path::Path;
use std::process::{Command, Output};

mod common;
use common::{albedo, shared, stderr};

/// Writes `bytes` as `name`, runs info and convert on it, and checks both fail
/// cleanly: exit 2, the file and `problem` in the message, nothing written.
fn rejects(dir: &Path, name: &str, bytes: &[u8], problem: &str) {
    let input = dir.join(name);
    std::fs::write(&input, bytes).unwrap();
    let out = dir.join(format!("{name}.out.ply"));
    for args in [
        vec!["info", input.to_str().unwrap()],
        vec!["convert", input.to_str().unwrap(), out.to_str().unwrap()],
    ] {
        let o = albedo(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name} {args:?}: {err}");
        assert!(err.starts_with("error: "), "{name}: {err}");
        assert!(
            err.contains(name),
            "{name}: message does not name the file: {err}"
        );
        assert!(
            err.to_lowercase().contains(&problem.to_lowercase()),
            "{name}: expected '{problem}' in: {err}"
        );
        assert!(o.stdout.is_empty(), "{name}: wrote to stdout");
    }
    assert!(!out.exists(), "{name}: output written despite the error");
    let leftovers: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with(".albedo-"))
        .collect();
    assert!(leftovers.is_empty(), "{name}: temporary files left behind");
}

fn ply_header(n: usize, format: &str) -> String {
    format!("ply\nformat {format} 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\nend_header\n")
}

fn pcd_header(n: usize, data: &str) -> String {
    format!("VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {data}\n")
}

#[test]
fn bad_files_fail_cleanly() {
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    // Empty files.
    for name in [
        "empty.ply",
        "empty.pcd",
        "empty.csv",
        "empty.bin",
        "empty.las",
        "empty.e57",
        "empty.pcd.bin",
    ] {
        rejects(d, name, b"", "empty");
    }
    // Truncated headers.
    rejects(
        d,
        "trunc_header.ply",
        b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nprop",
        "truncated header",
    );
    rejects(
        d,
        "trunc_header.pcd",
        b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\n",
        "truncated header",
    );
    rejects(d, "trunc_header.las", b"LASF\x00\x00\x00\x00", "las");
    rejects(d, "trunc_header.e57", b"ASTM-E57\x00\x00", "e57");
    // Truncated data / a header promising more points than the data holds.
    let mut ply = ply_header(1000, "binary_little_endian").into_bytes();
    ply.extend(std::iter::repeat_n(0u8, 12 * 10 + 5));
    rejects(
        d,
        "short.ply",
        &ply,
        "header says 1000 vertices, data holds 10",
    );
    let mut pcd = pcd_header(240_000, "binary").into_bytes();
    pcd.extend(std::iter::repeat_n(0u8, 12 * 12_003));
    rejects(
        d,
        "scan.pcd",
        &pcd,
        "header says 240000 points, data holds 12003",
    );
    let ascii = format!("{}1 2 3\n4 5 6\n", pcd_header(3, "ascii"));
    rejects(
        d,
        "short_ascii.pcd",
        ascii.as_bytes(),
        "header says 3 points, data holds 2",
    );
    let mut comp = pcd_header(100, "binary_compressed").into_bytes();
    comp.extend_from_slice(&50u32.to_le_bytes());
    comp.extend_from_slice(&1200u32.to_le_bytes());
    comp.extend_from_slice(&[0u8; 10]);
    rejects(d, "short_compressed.pcd", &comp, "truncated data");
    rejects(
        d,
        "short.csv",
        b"x,y,z\n1,2,3\n4,5\n",
        "line 3 has 2 values",
    );
    // Wrong magic.
    rejects(
        d,
        "magic.ply",
        b"plx\nformat ascii 1.0\nend_header\n",
        "not a PLY file",
    );
    rejects(
        d,
        "magic.pcd",
        b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\n",
        "not a PCD file",
    );
    rejects(
        d,
        "magic.las",
        b"LASX0000000000000000000000000000000000000000000000",
        "LASF",
    );
    rejects(d, "magic.e57", &[0u8; 2048], "e57");
    // Unknown field types.
    let bad_type = b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty quad z\nend_header\n1 2 3\n";
    rejects(d, "type.ply", bad_type, "unknown property type 'quad'");
    let bad_pcd = b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 2\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 2 3\n";
    rejects(d, "type.pcd", bad_pcd, "unknown field type for 'z'");
    // A PLY with a face element only.
    let faces = b"ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n3 0 1 2\n";
    rejects(d, "faces.ply", faces, "no vertex element");
    // KITTI / nuScenes sizes.
    rejects(d, "odd.bin", &[0u8; 16 * 7 + 5], "not a multiple of 16");
    rejects(d, "odd.pcd.bin", &[0u8; 20 * 3 + 4], "not a multiple of 20");
    // A label sidecar that does not match.
    std::fs::create_dir_all(d.join("seq")).unwrap();
    std::fs::write(d.join("seq/frame.label"), [0u8; 12]).unwrap();
    rejects(
        &d.join("seq"),
        "frame.bin",
        &[0u8; 32],
        "label file holds 3 values",
    );
}

#[test]
fn nan_and_inf_coordinates_are_kept_and_counted() {
    let d = tempfile::tempdir().unwrap();
    let input = d.path().join("nan.csv");
    std::fs::write(
        &input,
        "x,y,z,intensity\n1,2,3,0.5\nnan,2,3,0.5\ninf,-inf,0,0.1\n4,5,6,0.2\n",
    )
    .unwrap();
    let o = albedo(&["info", input.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["points"], 4);
    assert_eq!(v["invalid"], 2);
    let out = d.path().join("nan.ply");
    let o = albedo(&["convert", input.to_str().unwrap(), out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = albedo(&["info", out.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        (v["points"].as_u64(), v["invalid"].as_u64()),
        (Some(4), Some(2))
    );
}

#[test]
fn info_json_has_the_contract_keys() {
    let Some(path) = shared("e57_pumpA/pumpAVisualReferenceImage.e57") else {
        return;
    };
    let o = albedo(&["info", path.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["format"], "e57");
    assert_eq!(v["points"], 155_201);
    assert_eq!(v["invalid"], 0);
    assert_eq!(v["grid"], serde_json::json!([1074, 345]));
    assert_eq!(v["origin"], serde_json::json!([0.0, 0.0, 0.0]));
    let fields = v["fields"].as_array().unwrap();
    let intensity = fields.iter().find(|f| f["name"] == "intensity").unwrap();
    assert!((intensity["min"].as_f64().unwrap() - 0.384).abs() < 1e-3);
    assert!((intensity["max"].as_f64().unwrap() - 0.698).abs() < 1e-3);
    for f in fields {
        for key in ["name", "type", "min", "max", "nan"] {
            assert!(f.get(key).is_some(), "field without {key}: {f}");
        }
    }
    assert_eq!(v["bounds"]["min"].as_array().unwrap().len(), 3);

    let Some(las) = shared("las_als/autzen_trim.laz") else {
        return;
    };
    let o = albedo(&["info", las.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        v["origin"],
        serde_json::Value::Null,
        "airborne: origin unknown, never (0,0,0)"
    );
    assert_eq!(v["grid"], serde_json::Value::Null);
    assert_eq!(v["points"], 110_000);
}

#[test]
fn convert_keeps_order_and_fields_and_honours_origin() {
    let Some(path) = shared("semantickitti_seq00/velodyne/000000.bin") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let csv = d.path().join("frame.csv");
    let o = albedo(&["convert", path.to_str().unwrap(), csv.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("sensor origin"),
        "the CSV target's loss is reported: {}",
        stderr(&o)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("x,y,z,intensity,label,instance"));
    assert_eq!(lines.count(), 124_668);
    // The first point of the .bin is the first row of the CSV.
    let bytes = std::fs::read(&path).unwrap();
    let x0 = f32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]);
    let first: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(first[0].parse::<f32>().unwrap(), x0);

    let ply = d.path().join("frame.ply");
    let o = albedo(&[
        "convert",
        csv.to_str().unwrap(),
        ply.to_str().unwrap(),
        "--origin",
        "0,0,1.73",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = albedo(&["info", ply.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["origin"], serde_json::json!([0.0, 0.0, 1.73]));
    assert_eq!(v["points"], 124_668);
}

#[test]
fn help_has_examples() {
    // The top level too (issue 19).
    let o = albedo(&["--help"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("Examples:")
            && text.contains("albedo demo")
            && text.contains("albedo reflectance "),
        "{text}"
    );
    for cmd in [
        "info",
        "convert",
        "normals",
        "simulate",
        "calibrate",
        "characterize",
        "reflectance",
        "segment",
        "roc",
        "render",
        "demo",
    ] {
        let o = albedo(&[cmd, "--help"]);
        assert_eq!(o.status.code(), Some(0));
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            text.contains("Examples:") && text.contains(&format!("albedo {cmd} ")),
            "{text}"
        );
    }
}

fn json_of(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stdout)))
}

#[test]
fn normals_on_the_pump_room_keep_every_field_and_face_the_sensor() {
    let Some(path) = shared("e57_pumpA/pumpAVisualReferenceImage.e57") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("pump.ply");
    let o = albedo(&[
        "normals",
        path.to_str().unwrap(),
        out.to_str().unwrap(),
        "--json",
        "--k",
        "30",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json_of(&o);
    assert_eq!(v["points"], 155_201);
    assert_eq!(v["with_normal"], 155_201);
    assert_eq!(v["share_facing_sensor"], 1.0);
    let o = albedo(&["info", out.to_str().unwrap(), "--json"]);
    let info = json_of(&o);
    let names: Vec<&str> = info["fields"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["name"].as_str().unwrap())
        .collect();
    for want in [
        "x",
        "y",
        "z",
        "intensity",
        "red",
        "green",
        "blue",
        "row",
        "column",
        "nx",
        "ny",
        "nz",
        "curvature",
        "range",
        "incidence_deg",
    ] {
        assert!(names.contains(&want), "{want} missing from {names:?}");
    }
    assert_eq!(info["grid"], serde_json::json!([1074, 345]));
    let field = |name: &str| {
        info["fields"]
            .as_array()
            .unwrap()
            .iter()
            .find(|f| f["name"] == name)
            .unwrap()
            .clone()
    };
    // Ranges from the README: 1.984–5.429 m; incidence within [0, 90].
    assert!((field("range")["min"].as_f64().unwrap() - 1.9836).abs() < 1e-3);
    assert!((field("range")["max"].as_f64().unwrap() - 5.4293).abs() < 1e-3);
    assert!(field("incidence_deg")["max"].as_f64().unwrap() <= 90.0);
    assert_eq!(field("nx")["nan"], 0);

    // Grid neighbours on the same organized scan.
    let grid_out = d.path().join("pump_grid.pcd");
    let o = albedo(&[
        "normals",
        path.to_str().unwrap(),
        grid_out.to_str().unwrap(),
        "--neighbours",
        "grid",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json_of(&o);
    assert_eq!(v["share_facing_sensor"], 1.0);
    assert!(v["share_with_normal"].as_f64().unwrap() > 0.99, "{v}");
}

#[test]
fn normals_need_an_origin_unless_unoriented() {
    let Some(path) = shared("las_als/warsaw_small.las") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("w.las");
    // A cloud with no origin, no GPS time, no scan angle: nothing to go on.
    let bare = d.path().join("bare.csv");
    let mut text = String::from("x,y,z,intensity\n");
    for i in 0..400 {
        text += &format!("{},{},0,0.5\n", i % 20, i / 20);
    }
    std::fs::write(&bare, text).unwrap();
    let o = albedo(&["normals", bare.to_str().unwrap(), out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("bare.csv") && stderr(&o).contains("--origin"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
    let o = albedo(&[
        "normals",
        bare.to_str().unwrap(),
        out.to_str().unwrap(),
        "--unoriented",
        "--k",
        "12",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("range and incidence_deg are NaN"),
        "{}",
        stderr(&o)
    );
    let info = json_of(&albedo(&["info", out.to_str().unwrap(), "--json"]));
    assert_eq!(info["points"], 400);
    let range = info["fields"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["name"] == "range")
        .unwrap()
        .clone();
    assert_eq!(range["nan"], 400);
    // With an origin above the survey, every normal faces it.
    let o = albedo(&[
        "normals",
        path.to_str().unwrap(),
        out.to_str().unwrap(),
        "--origin",
        "639930,485160,1000",
        "--json",
        "--k",
        "12",
    ]);
    assert_eq!(json_of(&o)["share_facing_sensor"], 1.0);
    // Grid neighbours need an organized scan.
    let o = albedo(&[
        "normals",
        path.to_str().unwrap(),
        out.to_str().unwrap(),
        "--unoriented",
        "--neighbours",
        "grid",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("organized"), "{}", stderr(&o));
}

#[test]
fn degenerate_neighbourhoods_get_nan_normals_and_a_warning() {
    let d = tempfile::tempdir().unwrap();
    let input = d.path().join("line.csv");
    // Ten collinear points and, far away, four copies of one point.
    let mut text = String::from("x,y,z\n");
    for i in 0..10 {
        text += &format!("{},0,0\n", i as f64 * 0.1);
    }
    for _ in 0..4 {
        text += "50,50,50\n";
    }
    std::fs::write(&input, text).unwrap();
    let out = d.path().join("line_out.csv");
    let o = albedo(&[
        "normals",
        input.to_str().unwrap(),
        out.to_str().unwrap(),
        "--origin",
        "0,5,0",
        "--k",
        "3",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json_of(&o);
    assert_eq!(v["degenerate"], 14, "{v}");
    assert_eq!(v["with_normal"], 0);
    assert!(
        stderr(&o).contains("14 points have a degenerate neighbourhood"),
        "{}",
        stderr(&o)
    );
    let written = std::fs::read_to_string(&out).unwrap();
    let header = written.lines().next().unwrap();
    assert_eq!(
        header,
        "x,y,z,nx,ny,nz,curvature,planarity,range,incidence_deg"
    );
    assert_eq!(written.lines().count(), 15);
    assert!(
        written.lines().nth(1).unwrap().contains(",nan,nan,nan,"),
        "{written}"
    );
}

#[test]
fn writing_a_read_only_format_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let input = d.path().join("p.csv");
    std::fs::write(&input, "x,y,z\n1,2,3\n").unwrap();
    let out = d.path().join("sweep.pcd.bin");
    let o = albedo(&["convert", input.to_str().unwrap(), out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("does not write"), "{}", stderr(&o));
    assert!(!out.exists());
}

#[test]
fn simulate_is_reproducible_and_writes_truth_and_a_sidecar() {
    let d = tempfile::tempdir().unwrap();
    let (a, b, c) = (
        d.path().join("a.ply"),
        d.path().join("b.ply"),
        d.path().join("c.ply"),
    );
    for (out, seed) in [(&a, "5"), (&b, "5"), (&c, "6")] {
        let o = albedo(&[
            "simulate",
            "--preset",
            "sculpture",
            out.to_str().unwrap(),
            "--seed",
            seed,
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    }
    let (ba, bb, bc) = (
        std::fs::read(&a).unwrap(),
        std::fs::read(&b).unwrap(),
        std::fs::read(&c).unwrap(),
    );
    assert!(ba == bb, "same seed, same bytes");
    assert!(ba != bc, "another seed, other noise");
    let info = json_of(&albedo(&["info", a.to_str().unwrap(), "--json"]));
    let points = info["points"].as_u64().unwrap();
    assert!((80_000..=120_000).contains(&points), "{points}");
    let names: Vec<&str> = info["fields"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["name"].as_str().unwrap())
        .collect();
    for want in [
        "label",
        "material",
        "kd_true",
        "ks_true",
        "nx_true",
        "ny_true",
        "nz_true",
        "incidence_true_deg",
        "range_true",
    ] {
        assert!(names.contains(&want), "{want} missing: {names:?}");
    }
    assert_eq!(info["origin"], serde_json::json!([0.0, 0.0, 1.6]));
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("a.materials.json")).unwrap())
            .unwrap();
    let mats = side["materials"].as_array().unwrap();
    assert!(mats.iter().any(|m| m["name"] == "bronze"));
    assert_eq!(mats[0]["id"], 0);
    // The same truth as calibration.toml and materials.toml, beside it.
    let truth = std::fs::read_to_string(d.path().join("a.true_materials.toml")).unwrap();
    assert_eq!(truth.matches("[[material]]").count(), mats.len(), "{truth}");
    assert!(truth.contains("name = \"bronze\""), "{truth}");
    let cal = std::fs::read_to_string(d.path().join("a.true_calibration.toml")).unwrap();
    assert!(cal.contains("[attenuation]"), "{cal}");
    // A preset written as a scene file scans to the same bytes.
    let (scene, from_file) = (
        d.path().join("sculpture.toml"),
        d.path().join("from_file.ply"),
    );
    let o = albedo(&[
        "simulate",
        "--preset",
        "sculpture",
        "--write-scene",
        scene.to_str().unwrap(),
        b.to_str().unwrap(),
        "--seed",
        "5",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = albedo(&[
        "simulate",
        scene.to_str().unwrap(),
        from_file.to_str().unwrap(),
        "--seed",
        "5",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        std::fs::read(&from_file).unwrap() == ba,
        "the written scene is the preset"
    );
}

#[test]
fn simulate_presets_write_folders_and_bad_scenes_fail_cleanly() {
    let d = tempfile::tempdir().unwrap();
    let folder = d.path().join("setup2");
    let o = albedo(&[
        "simulate",
        "--preset",
        "setup2",
        folder.to_str().unwrap(),
        "--to",
        "csv",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let files: Vec<_> = std::fs::read_dir(&folder)
        .unwrap()
        .filter_map(|e| e.ok())
        .collect();
    assert_eq!(
        files.len(),
        8 * 6 + 3,
        "one file per material and position, plus materials.json and the true calibration and materials"
    );
    let truth = std::fs::read_to_string(folder.join("true_materials.toml")).unwrap();
    assert_eq!(truth.matches("[[material]]").count(), 8, "{truth}");
    assert!(
        std::fs::read_to_string(folder.join("true_calibration.toml"))
            .unwrap()
            .contains("[attenuation]")
    );
    assert!(folder.join("black_foam_45deg.csv").is_file());
    let scene = d.path().join("bad.toml");
    std::fs::write(&scene, "[scanner]\ntype = \"terrestrial\"\nazimuth_deg = [0, 1, 0.5]\nelevation_deg = [0, 1, 0.5]\n[[material]]\nname = \"x\"\nmodel = \"phong\"\nkd = 0.5\n").unwrap();
    let out = d.path().join("bad.ply");
    let o = albedo(&["simulate", scene.to_str().unwrap(), out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("bad.toml") && stderr(&o).contains("unknown model 'phong'"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
    let o = albedo(&["simulate", "--preset", "nope", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("setup1, setup2, setup2-outdoor, sculpture"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn calibrate_recovers_the_simulated_attenuation_of_setup1() {
    let d = tempfile::tempdir().unwrap();
    let folder = d.path().join("setup1");
    let o = albedo(&["simulate", "--preset", "setup1", folder.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let mut files: Vec<String> = std::fs::read_dir(&folder)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path().display().to_string())
        .filter(|p| p.contains("grey_foam_"))
        .collect();
    files.sort();
    assert_eq!(files.len(), 6);
    let out = d.path().join("calibration.toml");
    let mut args = vec!["calibrate"];
    args.extend(files.iter().map(String::as_str));
    args.extend([
        "--reflectance",
        "0.25",
        "-o",
        out.to_str().unwrap(),
        "--model",
        "table",
    ]);
    let o = albedo(&args);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let cal = albedo::reflectance::calibrate::CalibrationFile::parse(
        &std::fs::read_to_string(&out).unwrap(),
    )
    .unwrap();
    // The preset's Z_att table (simulate/presets.rs).
    let truth = albedo::reflectance::Attenuation::Table {
        range: vec![1.6, 4.0, 6.4, 8.0, 12.0, 20.0],
        factor: vec![1.0, 0.92, 0.76, 0.64, 0.46, 0.28],
    };
    for r in [1.6, 4.0, 6.4, 8.0, 12.0, 20.0] {
        let e = cal.attenuation.evaluate(r) / truth.evaluate(r) - 1.0;
        assert!(e.abs() < 0.01, "Z_att at {r} m off by {:.2} %", e * 100.0);
    }
    for r in [2.8, 5.2, 7.2, 10.0, 16.0] {
        let e = cal.attenuation.evaluate(r) / truth.evaluate(r) - 1.0;
        assert!(
            e.abs() < 0.03,
            "Z_att at {r} m (between distances) off by {:.2} %",
            e * 100.0
        );
    }
    assert_eq!(cal.quality.reflectance, Some(0.25));
    assert_eq!(cal.candidates.len(), 4);
    let png = std::fs::read(d.path().join("calibration_attenuation.png")).unwrap();
    assert_eq!(&png[..4], b"\x89PNG", "Fig. 4 plot beside the output");
    // One distance cannot determine a power law: a clear failure, no file.
    let lone = d.path().join("lone.toml");
    let o = albedo(&[
        "calibrate",
        &files[0],
        "--reflectance",
        "0.25",
        "-o",
        lone.to_str().unwrap(),
        "--model",
        "power",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("cannot determine"), "{}", stderr(&o));
    assert!(!lone.exists());
}

#[test]
fn characterize_recovers_setup2_materials() {
    let d = tempfile::tempdir().unwrap();
    let (s1, s2) = (d.path().join("s1"), d.path().join("s2"));
    for (preset, dir) in [("setup1", &s1), ("setup2", &s2)] {
        let o = albedo(&["simulate", "--preset", preset, dir.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    }
    let files = |dir: &Path, prefix: &str| -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .map(|e| e.path().display().to_string())
            .filter(|p| {
                Path::new(p)
                    .file_name()
                    .unwrap()
                    .to_string_lossy()
                    .starts_with(prefix)
            })
            .collect();
        v.sort();
        v
    };
    let cal = d.path().join("cal.toml");
    let mut args = vec!["calibrate".to_string()];
    args.extend(files(&s1, "grey_foam_"));
    args.extend(
        [
            "--reflectance",
            "0.25",
            "-o",
            cal.to_str().unwrap(),
            "--model",
            "table",
        ]
        .map(String::from),
    );
    let o = albedo(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let alu = d.path().join("alu.toml");
    let mut args = vec!["characterize".to_string()];
    args.extend(files(&s2, "aluminium_"));
    args.extend(
        [
            "--name",
            "aluminium",
            "--calibration",
            cal.to_str().unwrap(),
            "-o",
            alu.to_str().unwrap(),
        ]
        .map(String::from),
    );
    let o = albedo(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let m = albedo::reflectance::materials::MaterialsFile::parse(
        &std::fs::read_to_string(&alu).unwrap(),
    )
    .unwrap();
    let best: Vec<_> = m.materials.iter().filter(|e| e.best).collect();
    assert_eq!(best.len(), 1);
    let bp = m
        .materials
        .iter()
        .find(|e| e.model == "blinn-phong")
        .expect("blinn-phong fitted");
    // The preset: kd 0.30, k_BP 0.45, n 40.
    assert!((bp.kd / 0.30 - 1.0).abs() < 0.02, "kd {}", bp.kd);
    assert!((bp.n.unwrap() / 40.0 - 1.0).abs() < 0.10, "n {:?}", bp.n);
    assert!(bp.kd_stderr > 0.0 && bp.n_stderr.unwrap() > 0.0);
    for plot in ["alu_aluminium_angle.png", "alu_kd.png", "alu_kbp.png"] {
        let png = std::fs::read(d.path().join(plot)).unwrap_or_else(|e| panic!("{plot}: {e}"));
        assert_eq!(&png[..4], b"\x89PNG", "{plot}");
    }
    // One angle cannot determine a specular shape: reported, not written.
    let one = d.path().join("one.toml");
    let o = albedo(&[
        "characterize",
        &files(&s2, "white_foam_0deg")[0],
        "--calibration",
        cal.to_str().unwrap(),
        "-o",
        one.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("not fitted: the incidence angles span only"),
        "{}",
        stderr(&o)
    );
    let one_file = albedo::reflectance::materials::MaterialsFile::parse(
        &std::fs::read_to_string(&one).unwrap(),
    )
    .unwrap();
    assert!(
        one_file.materials.iter().all(|e| e.model == "lambertian"),
        "{one_file:?}"
    );
    assert!(
        (one_file.materials[0].kd / 0.85 - 1.0).abs() < 0.02,
        "white foam kd {}",
        one_file.materials[0].kd
    );
    // Merge.
    let all = d.path().join("all.toml");
    let o = albedo(&[
        "characterize",
        "--merge",
        alu.to_str().unwrap(),
        one.to_str().unwrap(),
        "-o",
        all.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let merged = albedo::reflectance::materials::MaterialsFile::parse(
        &std::fs::read_to_string(&all).unwrap(),
    )
    .unwrap();
    assert_eq!(merged.materials.iter().filter(|e| e.best).count(), 2);
    // A calibration whose table is broken is refused, naming the file.
    let broken = d.path().join("broken_cal.toml");
    std::fs::write(&broken, "[attenuation]\nmodel = \"table\"\nrange = [2, 1]\nfactor = [1, 0.5]\n[quality]\nmodel = \"table\"\nrmse = 0\nr2 = 1\naic = 0\nbic = 0\npoints = 1\n").unwrap();
    let o = albedo(&[
        "characterize",
        &files(&s2, "white_foam_0deg")[0],
        "--calibration",
        broken.to_str().unwrap(),
        "-o",
        one.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("broken_cal.toml") && stderr(&o).contains("increase"),
        "{}",
        stderr(&o)
    );
    // Unreadable TOML names the file.
    let bad = d.path().join("bad.toml");
    std::fs::write(&bad, "[[material]]\nname = 3\n").unwrap();
    let o = albedo(&[
        "characterize",
        "--merge",
        bad.to_str().unwrap(),
        "-o",
        all.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("bad.toml"), "{}", stderr(&o));
}

/// Issue 19: outputs get their mode from the umask, like any tool's (the
/// temporary file they are written to would otherwise leave them 0600).
#[cfg(unix)]
#[test]
fn outputs_are_readable_by_others_under_umask_022() {
    use std::os::unix::fs::PermissionsExt;
    let d = tempfile::tempdir().unwrap();
    let input = d.path().join("in.xyz");
    std::fs::write(
        &input,
        "x y z intensity\n0 0 0 0.5\n1 0 0 0.25\n0 1 0 0.75\n",
    )
    .unwrap();
    for (out, extra) in [
        ("out.ply", ""),
        ("out.laz", ""),
        ("out.e57", ""),
        ("out.csv", ""),
    ] {
        let out = d.path().join(out);
        let script = format!(
            "umask 022; exec '{}' convert '{}' '{}' --origin 0,0,1 {extra}",
            env!("CARGO_BIN_EXE_albedo"),
            input.display(),
            out.display()
        );
        let o = Command::new("sh").arg("-c").arg(&script).output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let mode = std::fs::metadata(&out).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o644, "{}: mode {mode:o}", out.display());
    }
}

/// Airborne LAS stores no trajectory: albedo reconstructs each flight
/// line's from the points (multi-return pulses, else scan angles), and on
/// the ground the incidence it derives matches the pulse's angle from nadir.
#[test]
fn airborne_incidence_matches_the_scan_angle_without_an_origin() {
    let Some(dir) = shared("las_als") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    for (file, how) in [
        (
            "autzen_trim.laz",
            "chosen over the track of its 8973 multi-return pulses",
        ),
        ("warsaw_small.las", "from scan angles"),
        ("mvk-thin.las", "from scan angles"),
        ("sample_c.las", "from scan angles"),
    ] {
        let out = d.path().join(format!("{file}.ply"));
        let o = albedo(&[
            "normals",
            dir.join(file).to_str().unwrap(),
            out.to_str().unwrap(),
            "--k",
            "16",
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(0), "{file}: {err}");
        assert!(
            err.contains("trajectory was reconstructed") && err.contains(how),
            "{file}: {err}"
        );
        // Each line's rays against the recorded scan angles, as the note says.
        for part in err.split("rays within ").skip(1) {
            let deg: f64 = part.split('°').next().unwrap().parse().unwrap();
            assert!(deg <= 3.0, "{file}: {err}");
        }
        let cloud = albedo::io::read(&out, &Default::default()).unwrap().cloud;
        let f = |n: &str| {
            let f = cloud.field(n).unwrap();
            (0..f.data.len())
                .map(|i| f.data.get_f64(i))
                .collect::<Vec<f64>>()
        };
        let (inc, angle, class, nz) = (
            f("incidence_deg"),
            f("scan_angle"),
            f("classification"),
            f("nz"),
        );
        let median_where = |flat: bool| {
            let mut d: Vec<f64> = (0..inc.len())
                .filter(|&i| class[i] == 2.0 && inc[i].is_finite())
                .filter(|&i| !flat || nz[i].abs() >= 3f64.to_radians().cos())
                .map(|i| (inc[i] - angle[i].abs()).abs())
                .collect();
            d.sort_by(f64::total_cmp);
            (d[d.len() / 2], d.len())
        };
        let ((all, n_all), (flat, n_flat)) = (median_where(false), median_where(true));
        eprintln!(
            "{file}: incidence vs |scan angle|, median: ground {all:.2}° ({n_all} points), level ground (normal within 3° of vertical) {flat:.2}° ({n_flat})"
        );
        assert!(flat <= 3.0, "{file}: {flat}");
    }
}
