//! `albedo compare`: the same simulated scene scanned from two positions,
//! mapped with the true calibration, agrees better in k_d than in raw
//! intensity; the JSON keys; groups inside one file; clean failures.

use std::path::Path;

mod common;
use common::{albedo, ok};

/// The sculpture preset from its own position and from a second one, each
/// mapped with the simulator's attenuation; returns the two k_d clouds.
fn two_positions(dir: &Path) -> (String, String) {
    let s = |p: &str| dir.join(p).display().to_string();
    ok(&[
        "simulate",
        "--preset",
        "sculpture",
        &s("s1.ply"),
        "--write-scene",
        &s("scene.toml"),
    ]);
    let scene = std::fs::read_to_string(dir.join("scene.toml")).unwrap();
    let mut lines: Vec<String> = scene.lines().map(String::from).collect();
    let pos = lines
        .iter()
        .position(|l| l.starts_with("position"))
        .unwrap();
    lines[pos] = "position = [4.0, -4.0, 1.6]".into();
    let rot = lines
        .iter()
        .position(|l| l.starts_with("rotation_deg"))
        .unwrap();
    lines[rot] = "rotation_deg = [0.0, 0.0, 45.0]".into();
    std::fs::write(dir.join("scene2.toml"), lines.join("\n")).unwrap();
    ok(&["simulate", &s("scene2.toml"), &s("s2.ply"), "--seed", "2"]);
    std::fs::write(
        dir.join("cal.toml"),
        "[attenuation]\nmodel = \"inverse-square\"\na = 40.0\nnear = 20.0\n",
    )
    .unwrap();
    for n in ["s1", "s2"] {
        ok(&[
            "reflectance",
            &s(&format!("{n}.ply")),
            &s(&format!("{n}_kd.ply")),
            "--calibration",
            &s("cal.toml"),
            "--k-normals",
            "20",
        ]);
    }
    (s("s1_kd.ply"), s("s2_kd.ply"))
}

#[test]
fn two_positions_agree_better_in_kd_than_in_raw_intensity() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = two_positions(d.path());
    let plot = d.path().join("ba.png");
    let o = ok(&[
        "compare",
        &a,
        &b,
        "--control",
        "smooth",
        "--plot",
        plot.to_str().unwrap(),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["field"], "kd");
    assert_eq!(v["control"], "smooth:20");
    let p = &v["pairs"][0];
    for key in [
        "a",
        "b",
        "matched",
        "radius",
        "normals_checked",
        "field",
        "intensity",
        "control",
        "group_field",
        "groups",
    ] {
        assert!(p.get(key).is_some(), "no key {key}: {p}");
    }
    for key in [
        "pairs",
        "median_abs_log_diff",
        "p90_abs_log_diff",
        "median_log_diff",
        "iqr_log",
        "median_over_iqr",
    ] {
        assert!(p["field"].get(key).is_some(), "no field.{key}: {p}");
    }
    assert!(p["matched"].as_u64().unwrap() > 10_000, "{p}");
    assert_eq!(p["normals_checked"], true);
    assert_eq!(p["group_field"], "label");
    let kd = p["field"]["median_abs_log_diff"].as_f64().unwrap();
    let raw = p["intensity"]["median_abs_log_diff"].as_f64().unwrap();
    let smooth = p["control"]["median_abs_log_diff"].as_f64().unwrap();
    eprintln!("two positions, true calibration: median |Δ ln| k_d {kd:.3}, raw {raw:.3}, smoothed {smooth:.3}");
    assert!(
        kd < 0.8 * raw && kd < 0.8 * smooth,
        "k_d {kd}, raw {raw}, smoothed {smooth}"
    );
    assert!(std::fs::metadata(&plot).unwrap().len() > 10_000);
    // Text output names both and the raw line.
    let o = ok(&["compare", &a, &b]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("s1_kd vs s2_kd") && text.contains("raw intensity"),
        "{text}"
    );
}

#[test]
fn groups_inside_one_file_and_clean_failures() {
    let d = tempfile::tempdir().unwrap();
    // Two interleaved "strips" of one plane, told apart by a field.
    let mut text = String::from("x,y,z,intensity,kd,strip\n");
    for i in 0..40 {
        for j in 0..40 {
            let strip = (i + j) % 2;
            let kd = if strip == 0 { 0.3 } else { 0.33 };
            text += &format!(
                "{},{},0,{},{kd},{strip}\n",
                i as f64 * 0.05,
                j as f64 * 0.05,
                0.2 + 0.1 * strip as f64
            );
        }
    }
    let f = d.path().join("strips.csv");
    std::fs::write(&f, text).unwrap();
    let f = f.to_str().unwrap();
    let o = ok(&["compare", f, "--by", "strip", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["pairs"].as_array().unwrap().len(), 1);
    assert_eq!(v["pairs"][0]["a"], "strips:strip=0");
    let kd = v["pairs"][0]["field"]["median_abs_log_diff"]
        .as_f64()
        .unwrap();
    assert!((kd - (0.33f64 / 0.3).ln()).abs() < 1e-4, "{v}");
    // A cloud of one point has no spacing to take the radius from.
    let one = d.path().join("one.csv");
    std::fs::write(&one, "x,y,z,intensity,kd\n0,0,0,0.5,0.3\n").unwrap();
    let one = one.to_str().unwrap();
    let o = ok(&["compare", one, one]);
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(
        said.contains("too few points to measure its spacing"),
        "{said}"
    );
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("no radius") && !out.contains("NaN"), "{out}");
    // The same plane with no k_d anywhere (all grazing, say): matched,
    // but nothing to compare, and it says so instead of printing NaN.
    let unmapped = d.path().join("unmapped.csv");
    let blank = std::fs::read_to_string(d.path().join("strips.csv"))
        .unwrap()
        .replace(",0.3,", ",nan,")
        .replace(",0.33,", ",nan,");
    std::fs::write(&unmapped, blank).unwrap();
    let o = ok(&["compare", f, unmapped.to_str().unwrap()]);
    let (said, out) = (
        String::from_utf8_lossy(&o.stderr),
        String::from_utf8_lossy(&o.stdout),
    );
    assert!(
        said.contains("none has a finite, positive kd in both"),
        "{said}"
    );
    assert!(
        out.contains("no matched pair has a finite, positive value"),
        "{out}"
    );
    assert!(!out.contains("NaN"), "{out}");
    for (args, says) in [
        (vec!["compare", f], "two clouds"),
        (vec!["compare", f, "--by", "nope"], "no field 'nope'"),
        (vec!["compare", f, f, "--field", "ks"], "no field 'ks'"),
        (
            vec!["compare", f, "--by", "strip", "--control", "blur"],
            "smooth",
        ),
        (vec!["compare", f, f, "--radius", "0"], "a distance > 0"),
        (vec!["compare", f, f, "--radius", "nan"], "a distance > 0"),
    ] {
        let o = albedo(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
}

/// The `two-positions` preset: one street corner from two stations.
fn two_stations(dir: &Path) -> (String, String) {
    let s = |p: &str| dir.join(p).display().to_string();
    ok(&["simulate", "--preset", "two-positions", &s("tp")]);
    (s("tp/station1.ply"), s("tp/station2.ply"))
}

fn compare_json(a: &str, b: &str) -> serde_json::Value {
    let o = ok(&["compare", a, b, "--json"]);
    serde_json::from_slice(&o.stdout).unwrap()
}

/// The median |Δ ln| of the field on one label (the first pair's group).
fn label_median(v: &serde_json::Value, label: u64) -> f64 {
    let groups = v["pairs"][0]["groups"].as_array().unwrap();
    let g = groups.iter().find(|g| g["group"] == label).unwrap();
    g["field"]["median_abs_log_diff"].as_f64().unwrap()
}

fn median_of(v: &serde_json::Value) -> f64 {
    v["pairs"][0]["field"]["median_abs_log_diff"]
        .as_f64()
        .unwrap()
}

#[test]
fn two_stations_calibrated_together_agree_where_one_by_one_they_cannot() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = two_stations(d.path());
    let s = |p: &str| d.path().join(p).display().to_string();
    std::fs::create_dir(d.path().join("joint")).unwrap();
    std::fs::create_dir(d.path().join("alone")).unwrap();
    let o = ok(&[
        "reflectance",
        &a,
        &b,
        "--self-calibrate",
        "--out-dir",
        &s("joint"),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["joint"], true, "{v}");
    assert_eq!(v["inputs"].as_array().unwrap().len(), 2);
    assert!(v["inputs"][0]["with_kd"].as_u64().unwrap() > 50_000, "{v}");
    let cal = std::fs::read_to_string(d.path().join("joint/calibration.toml")).unwrap();
    assert!(
        cal.contains("[scans]") && cal.contains("\"station1\"") && cal.contains("tie_patches"),
        "{cal}"
    );
    for n in ["station1", "station2"] {
        ok(&[
            "reflectance",
            &s(&format!("tp/{n}.ply")),
            &s(&format!("alone/{n}.ply")),
            "--self-calibrate",
        ]);
    }
    let joint = compare_json(&s("joint/station1.ply"), &s("joint/station2.ply"));
    let alone = compare_json(&s("alone/station1.ply"), &s("alone/station2.ply"));
    let (j, one) = (median_of(&joint), median_of(&alone));
    eprintln!("two stations: median |Δ ln k_d| joint {j:.3}, one by one {one:.3}");
    for g in joint["pairs"][0]["groups"].as_array().unwrap() {
        eprintln!(
            "  label {}: joint {:.3}",
            g["group"], g["field"]["median_abs_log_diff"]
        );
    }
    assert!(j <= 0.05, "joint {j}");
    assert!(one > 4.0 * j, "one by one {one}, joint {j}");
    // Several inputs self-calibrated together map with `--model auto` by
    // default (a log line says so): one g(θ) for the scene cannot follow
    // the glossy column's lobe, nor the foliage's slow fall (far rougher
    // than the asphalt and stone that set g); each such segment's own
    // curve (cos θ under its lobe, or Oren–Nayar's rough term), fitted to
    // the map's prediction of I/Z, takes g's place there.
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(said.contains("--model auto by default"), "{said}");
    std::fs::create_dir(d.path().join("plain")).unwrap();
    ok(&[
        "reflectance",
        &a,
        &b,
        "--self-calibrate",
        "--model",
        "blinn-phong",
        "--out-dir",
        &s("plain"),
    ]);
    let plain = compare_json(&s("plain/station1.ply"), &s("plain/station2.ply"));
    assert!(d.path().join("joint/auto_curves.png").exists());
    assert!(!d.path().join("plain/auto_curves.png").exists());
    let surface = label_median;
    let each: Vec<f64> = (1..=5).map(|l| surface(&joint, l)).collect();
    eprintln!("two stations, default (auto): by label {each:.3?}");
    assert!(each.iter().all(|&m| m <= 0.10), "{each:?}");
    // The column (4) and the foliage (5) are what auto changes.
    for label in [4, 5] {
        let (one_model, own) = (surface(&plain, label), surface(&joint, label));
        assert!(one_model > 2.0 * own, "label {label}: {one_model} → {own}");
    }
    // The calibration written is reusable, per input: the same k_d again
    // (under a calibration file the model is named: auto is the default
    // only of a joint self-calibration).
    std::fs::create_dir(d.path().join("again")).unwrap();
    ok(&[
        "reflectance",
        &a,
        &b,
        "--calibration",
        &s("joint/calibration.toml"),
        "--model",
        "auto",
        "--out-dir",
        &s("again"),
    ]);
    let again = compare_json(&s("joint/station1.ply"), &s("again/station1.ply"));
    assert!(median_of(&again) < 1e-6, "{again}");
}

/// An example scene (`examples/scenes/NAME.toml`) from its own station and
/// from a second, made by the `edits` of its text (each once: the first
/// `[scanner]`'s position, rotation, seed), simulated into
/// DIR/{stem}1.ply and DIR/{stem}2.ply.
fn scene_from_two_stations(
    dir: &Path,
    (name, stem): (&str, &str),
    edits: &[(&str, &str)],
) -> (String, String) {
    let s = |p: &str| dir.join(p).display().to_string();
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/scenes");
    let scene = std::fs::read_to_string(scenes.join(format!("{name}.toml"))).unwrap();
    let second = edits
        .iter()
        .fold(scene.clone(), |t, (from, to)| t.replacen(from, to, 1));
    assert_ne!(scene, second);
    for (k, text) in [(1, &scene), (2, &second)] {
        let toml = s(&format!("{stem}{k}.toml"));
        std::fs::write(&toml, text).unwrap();
        ok(&["simulate", &toml, &s(&format!("{stem}{k}.ply"))]);
    }
    (s(&format!("{stem}1.ply")), s(&format!("{stem}2.ply")))
}

/// The pairs scene from its own station and from one at (5, −6, 1.8)
/// turned 33.7° (`examples/scenes/pairs.toml`, the `[scanner]` edited).
fn pairs_from_two_stations(dir: &Path) -> (String, String) {
    scene_from_two_stations(
        dir,
        ("pairs", "p"),
        &[
            ("position = [0.0, 0.0, 1.8]", "position = [5.0, -6.0, 1.8]"),
            (
                "rotation_deg = [0.0, 0.0, 0.0]",
                "rotation_deg = [0.0, 0.0, 33.7]",
            ),
        ],
    )
}

/// `--model auto` over several inputs finds its curves over them pooled:
/// a flat glossy sign seen at about one angle from each station spans too
/// few angles in either scan alone to earn a curve, and both together.
#[test]
fn a_glossy_sign_seen_at_one_angle_from_each_station_agrees_under_pooled_curves() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = pairs_from_two_stations(d.path());
    let s = |p: &str| d.path().join(p).display().to_string();
    std::fs::create_dir(d.path().join("joint")).unwrap();
    let o = ok(&[
        "reflectance",
        &a,
        &b,
        "--self-calibrate",
        "--out-dir",
        &s("joint"),
    ]);
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(said.contains("--model auto over 2 inputs pooled"), "{said}");
    // The curves as a picture, beside the outputs.
    let plot = std::fs::metadata(d.path().join("joint/auto_curves.png")).unwrap();
    assert!(plot.len() > 10_000, "{plot:?}");
    let joint = compare_json(&s("joint/p1.ply"), &s("joint/p2.ply"));
    // The same calibration, each station's curves found on its own.
    for n in ["p1", "p2"] {
        ok(&[
            "reflectance",
            &s(&format!("{n}.ply")),
            &s(&format!("{n}_own.ply")),
            "--calibration",
            &s("joint/calibration.toml"),
            "--model",
            "auto",
        ]);
    }
    let own = compare_json(&s("p1_own.ply"), &s("p2_own.ply"));
    let (pooled, alone) = (label_median(&joint, 6), label_median(&own, 6));
    eprintln!("sign film: median |Δ ln k_d| pooled curves {pooled:.3}, per station {alone:.3}");
    assert!(pooled <= 0.05, "pooled {pooled}");
    assert!(alone > 2.0 * pooled, "per station {alone}, pooled {pooled}");
    assert!(median_of(&joint) <= 0.05, "{joint}");
}

/// A scene built after auto's rules were fixed (`examples/scenes/yard.toml`)
/// from its two stations, jointly self-calibrated by default: its small
/// steel bin (a Beckmann lobe on a 0.4 m cylinder, normals ~0.75° off)
/// gets its own curve only because the gate counts each sample's miss
/// beyond what 1° of normal error explains, and each station's samples
/// about their own level; without that it was mapped under the scene's
/// g(θ) and the stations differed by a factor of 3.4 on it (as they still
/// do with one model everywhere).
#[test]
fn a_small_glossy_bin_whose_normals_are_off_by_a_degree_gets_its_own_curve() {
    let d = tempfile::tempdir().unwrap();
    let s = |p: &str| d.path().join(p).display().to_string();
    scene_from_two_stations(
        d.path(),
        ("yard", "y"),
        &[
            ("position = [0.0, 0.0, 1.5]", "position = [2.0, 11.0, 1.7]"),
            (
                "rotation_deg = [0.0, 0.0, 0.0]",
                "rotation_deg = [0.0, 0.0, -50.0]",
            ),
            ("seed = 3", "seed = 4"),
        ],
    );
    for (dir, model) in [("auto", None), ("one", Some("blinn-phong"))] {
        std::fs::create_dir(d.path().join(dir)).unwrap();
        let mut args = vec!["reflectance", "--self-calibrate", "--out-dir"];
        let (out, a, b) = (s(dir), s("y1.ply"), s("y2.ply"));
        args.extend([out.as_str(), a.as_str(), b.as_str()]);
        if let Some(m) = model {
            args.extend(["--model", m]);
        }
        ok(&args);
    }
    let auto = compare_json(&s("auto/y1.ply"), &s("auto/y2.ply"));
    let one = compare_json(&s("one/y1.ply"), &s("one/y2.ply"));
    let (bin, bin_one) = (label_median(&auto, 4), label_median(&one, 4));
    eprintln!(
        "yard: bin median |Δ ln k_d| auto {bin:.3}, one model {bin_one:.3}; overall {:.3}",
        median_of(&auto)
    );
    assert!(bin <= 0.10, "bin {bin}");
    assert!(bin_one > 5.0 * bin, "one model {bin_one}, auto {bin}");
    assert!(median_of(&auto) <= 0.05, "{auto}");
}

/// The street corner at 8 bits (the preset's first station with
/// `quantisation = "8bit"`, the second where the preset puts it): its matte
/// plaster wall, seen at 3–13° from one station and 24–39° from the other,
/// spans 20° only between the two views. A weak lobe fitted there
/// (k_s / k_d 0.11) took in what the joint calibration's errors along the
/// wall leave, and the views then differed by a gain (0.075, overall
/// 0.050); such a lobe is now refused under 0.3 k_d, and the log says so.
#[test]
fn a_matte_wall_seen_at_one_angle_from_each_station_gets_no_weak_lobe() {
    let d = tempfile::tempdir().unwrap();
    let s = |p: &str| d.path().join(p).display().to_string();
    ok(&[
        "simulate",
        "--preset",
        "two-positions",
        &s("tp"),
        "--write-scene",
        &s("tp.toml"),
    ]);
    let scene = std::fs::read_to_string(d.path().join("tp.toml")).unwrap();
    let first = scene.split("# ---- next scan ----").next().unwrap();
    let first = first.replacen("quantisation = \"16bit\"", "quantisation = \"8bit\"", 1);
    let second = first
        .replacen(
            "position = [0.0, 0.0, 1.6]",
            "position = [6.0, -12.0, 1.6]",
            1,
        )
        .replacen(
            "rotation_deg = [0.0, 0.0, 0.0]",
            "rotation_deg = [0.0, 0.0, 63.0]",
            1,
        );
    assert!(first.contains("8bit") && second != first);
    for (k, text, seed) in [(1, &first, "5"), (2, &second, "6")] {
        let toml = s(&format!("q{k}.toml"));
        std::fs::write(&toml, text).unwrap();
        ok(&["simulate", &toml, &s(&format!("q{k}.ply")), "--seed", seed]);
    }
    std::fs::create_dir(d.path().join("j")).unwrap();
    let (out, a, b) = (s("j"), s("q1.ply"), s("q2.ply"));
    let o = ok(&["reflectance", &a, &b, "--self-calibrate", "--out-dir", &out]);
    let said = String::from_utf8_lossy(&o.stderr);
    // The log counts such surfaces: one here until the wider jet at limbs
    // (session 27), none since; the wall's agreement below is the test.
    assert!(
        said.contains("seen over enough angles only between the inputs, with a lobe under 0.3 k_d"),
        "{said}"
    );
    let joint = compare_json(&s("j/q1.ply"), &s("j/q2.ply"));
    let plaster = label_median(&joint, 2);
    eprintln!(
        "8-bit corner: plaster median |Δ ln k_d| {plaster:.3}, overall {:.3}",
        median_of(&joint)
    );
    assert!(plaster <= 0.05, "plaster {plaster}");
    assert!(median_of(&joint) <= 0.04, "{joint}");
}

/// The first target, as a user gets it: the simulator writes its
/// truth in albedo's formats, and with it (Z_att and each material's
/// model), on the default normals (taken at the point where the surface
/// bends: the jet), every surface of the two stations agrees within 0.05;
/// with the PCA plane's normals (`--no-jet`) the glossy column does not
/// (its incidence leans towards the scanner at its limbs).
#[test]
fn with_the_true_calibration_every_surface_agrees_between_the_stations() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = two_stations(d.path());
    let s = |p: &str| d.path().join(p).display().to_string();
    let (cal, mat) = (s("tp/true_calibration.toml"), s("tp/true_materials.toml"));
    let text = std::fs::read_to_string(&mat).unwrap();
    assert!(
        text.contains("\"painted metal\"") && text.contains("oren-nayar"),
        "{text}"
    );
    let per_surface = |jet: bool| -> Vec<f64> {
        for (input, n) in [(&a, "1"), (&b, "2")] {
            let normals = s(&format!("n{n}.ply"));
            let mut args = vec!["normals", input.as_str(), &normals];
            if !jet {
                args.push("--no-jet");
            }
            ok(&args);
            let out = s(&format!("t{n}.ply"));
            ok(&[
                "reflectance",
                &normals,
                &out,
                "--calibration",
                &cal,
                "--materials",
                &mat,
            ]);
        }
        let v = compare_json(&s("t1.ply"), &s("t2.ply"));
        let groups = v["pairs"][0]["groups"].as_array().unwrap().clone();
        assert_eq!(groups.len(), 5, "{v}");
        let m: Vec<f64> = groups
            .iter()
            .map(|g| g["field"]["median_abs_log_diff"].as_f64().unwrap())
            .collect();
        eprintln!(
            "two stations, true calibration and materials{}: overall {:.3}, by label {m:.3?}",
            if jet { "" } else { ", --no-jet" },
            median_of(&v)
        );
        m
    };
    let jet = per_surface(true);
    assert!(jet.iter().all(|&m| m <= 0.05), "{jet:?}");
    // In one command: reflectance's own geometry stage has the same default.
    let direct = s("direct1.ply");
    ok(&[
        "reflectance",
        &a,
        &direct,
        "--calibration",
        &cal,
        "--materials",
        &mat,
    ]);
    let same = compare_json(&s("t1.ply"), &direct);
    assert!(median_of(&same) < 1e-6, "{same}");
    let pca = per_surface(false);
    assert!(
        pca[3] > 2.0 * jet[3],
        "the column: PCA {pca:?}, jet {jet:?}"
    );
}

#[test]
fn several_inputs_fail_cleanly_and_write_nothing() {
    let d = tempfile::tempdir().unwrap();
    let s = |p: &str| d.path().join(p).display().to_string();
    // Two small planes far apart (no surface in common), and one with no intensity.
    let plane = |dx: f64, with_intensity: bool| {
        let mut text = String::from(if with_intensity {
            "x,y,z,intensity\n"
        } else {
            "x,y,z\n"
        });
        for i in 0..60 {
            for j in 0..60 {
                let (x, y) = (dx + i as f64 * 0.05, j as f64 * 0.05);
                let r2 = x * x + y * y + 4.0;
                if with_intensity {
                    text += &format!("{x},{y},-2,{}\n", 0.3 * 2.0 / r2.sqrt() / r2 * 10.0);
                } else {
                    text += &format!("{x},{y},-2\n");
                }
            }
        }
        text
    };
    std::fs::write(d.path().join("near.csv"), plane(1.0, true)).unwrap();
    std::fs::write(d.path().join("far.csv"), plane(500.0, true)).unwrap();
    std::fs::write(d.path().join("dark.csv"), plane(1.0, false)).unwrap();
    std::fs::create_dir(d.path().join("out")).unwrap();
    let (near, far, dark, out) = (s("near.csv"), s("far.csv"), s("dark.csv"), s("out"));
    for (args, says) in [
        (
            vec!["reflectance", &near, &far, &dark, "--origin", "0,0,0"],
            "--out-dir",
        ),
        (
            vec![
                "reflectance",
                &near,
                &far,
                "--out-dir",
                &out,
                "--origins",
                "0,0,0",
            ],
            "2 inputs",
        ),
        (
            vec![
                "reflectance",
                &near,
                &dark,
                "--out-dir",
                &out,
                "--origin",
                "0,0,0",
            ],
            "dark.csv",
        ),
        (
            vec![
                "reflectance",
                &near,
                &near,
                "--out-dir",
                &out,
                "--origin",
                "0,0,0",
            ],
            "two inputs with one file name",
        ),
        (
            vec![
                "reflectance",
                &near,
                "--out-dir",
                &s("nope"),
                "--origin",
                "0,0,0",
            ],
            "nope",
        ),
        (
            vec!["reflectance", &near, &far, "--out-dir", &out],
            "origin",
        ),
    ] {
        let o = albedo(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert_eq!(
            std::fs::read_dir(d.path().join("out")).unwrap().count(),
            0,
            "{args:?} wrote something"
        );
    }
    // No surface in common: a warning, then one calibration each.
    let o = ok(&[
        "reflectance",
        &near,
        &far,
        "--out-dir",
        &out,
        "--origins",
        "0,0,0;499,0,0",
        "--self-calibrate",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no surface is seen by two"), "{err}");
    for f in [
        "near.csv",
        "far.csv",
        "near_calibration.toml",
        "far_calibration.toml",
    ] {
        assert!(d.path().join("out").join(f).exists(), "no {f}: {err}");
    }
}
