//! `albedo view` in a real browser: headless Chromium opens the page from
//! disk (no server, no network), draws it, and the screenshot shows the
//! cloud in the colour map's hues; the page raises no JavaScript error and
//! names no address on the network.
//!
//! Chromium comes from the README's test command (Debian's `chromium`);
//! `ALBEDO_CHROMIUM` may name another binary. Without one these tests fail
//! and say how to get it: a browser test that cannot run is not a pass.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;
use common::{albedo, ok, shared};

fn chromium() -> PathBuf {
    if let Some(p) = std::env::var_os("ALBEDO_CHROMIUM") {
        return PathBuf::from(p);
    }
    for name in ["chromium", "chromium-browser", "google-chrome"] {
        if let Ok(o) = Command::new("which").arg(name).output() {
            if o.status.success() {
                return PathBuf::from(String::from_utf8_lossy(&o.stdout).trim());
            }
        }
    }
    panic!(
        "no Chromium for the browser tests: run the README's test command (scripts/test.sh installs \
         Debian's chromium), or set ALBEDO_CHROMIUM"
    );
}

/// Headless Chromium on `page` (with `hash`), with a fresh profile; `what`
/// is `--screenshot=FILE` or `--dump-dom`.
fn browse(page: &Path, hash: &str, what: &str, profile: &Path) -> Output {
    Command::new(chromium())
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-quic",
            "--no-first-run",
            "--window-size=1200,800",
            "--virtual-time-budget=20000",
            &format!("--user-data-dir={}", profile.display()),
            what,
            &format!("file://{}{hash}", page.display()),
        ])
        .output()
        .expect("run chromium")
}

/// What the screenshot shows: the share of pixels not background, how
/// many of twelve 30° hue bins hold at least 0.5 % of the coloured ones,
/// and the drawn pixel nearest the middle.
fn look(png_path: &Path) -> (f64, usize, (usize, usize)) {
    let decoder = png::Decoder::new(std::fs::File::open(png_path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let (w, h) = (info.width as usize, info.height as usize);
    assert!(w >= 1000 && h >= 700, "screenshot {w}×{h}");
    let background = [0x1b, 0x1d, 0x22];
    let mut drawn = 0usize;
    let mut bins = [0usize; 12];
    let mut middle = (0, 0);
    let mut best = usize::MAX;
    for (k, p) in buf[..w * h * channels].chunks(channels).enumerate() {
        let rgb = [p[0] as i32, p[1] as i32, p[2] as i32];
        if (0..3).all(|k| (rgb[k] - background[k]).abs() <= 12) {
            continue;
        }
        drawn += 1;
        let (x, y) = (k % w, k / w);
        let d = x.abs_diff(w / 2).pow(2) + y.abs_diff(h / 2).pow(2);
        if d < best {
            best = d;
            middle = (x, y);
        }
        let (max, min) = (*rgb.iter().max().unwrap(), *rgb.iter().min().unwrap());
        if max - min < 40 {
            continue; // grey: no hue
        }
        let (r, g, b) = (rgb[0] as f64, rgb[1] as f64, rgb[2] as f64);
        let d = (max - min) as f64;
        let hue = if max == rgb[0] {
            60.0 * (((g - b) / d).rem_euclid(6.0))
        } else if max == rgb[1] {
            60.0 * ((b - r) / d + 2.0)
        } else {
            60.0 * ((r - g) / d + 4.0)
        };
        bins[((hue / 30.0) as usize).min(11)] += 1;
    }
    let coloured: usize = bins.iter().sum();
    let hues = bins
        .iter()
        .filter(|&&c| c as f64 >= 0.005 * coloured as f64 && c > 0)
        .count();
    (drawn as f64 / (w * h) as f64, hues, middle)
}

/// The value of `<html data-NAME="...">` in a dumped DOM.
fn attribute<'a>(dom: &'a str, name: &str) -> Option<&'a str> {
    dom.split(&format!("data-{name}=\""))
        .nth(1)?
        .split('"')
        .next()
}

/// The page draws in Chromium, raises no error, names no network address,
/// and the screenshot is the cloud in at least four hues over ≥ 5 % of it.
fn check_in_browser(page: &Path, dir: &Path) -> (f64, usize) {
    let html = std::fs::read_to_string(page).unwrap();
    for (at, _) in html.match_indices("http") {
        let url: String = html[at..]
            .chars()
            .take_while(|c| !c.is_whitespace() && !"\"'`)<>".contains(*c))
            .collect();
        if url.starts_with("http://") || url.starts_with("https://") {
            // The XHTML namespace three.js creates its canvas in: a name, never fetched.
            assert_eq!(
                url, "http://www.w3.org/1999/xhtml",
                "a network address in the page"
            );
        }
    }
    let dom = browse(page, "", "--dump-dom", &dir.join("profile-dom"));
    let dom = String::from_utf8_lossy(&dom.stdout);
    let state = attribute(&dom, "albedo").unwrap_or("no state: the page's script did not run");
    assert!(state.starts_with("drawn "), "page state: {state}");
    let shot = dir.join("shot.png");
    let o = browse(
        page,
        "#bare",
        &format!("--screenshot={}", shot.display()),
        &dir.join("profile-shot"),
    );
    assert!(
        shot.exists(),
        "no screenshot: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let (drawn, hues, (x, y)) = look(&shot);
    // A click on a drawn pixel shows that point's fields.
    let dom = browse(
        page,
        &format!("#pick={x},{y}"),
        "--dump-dom",
        &dir.join("profile-pick"),
    );
    let dom = String::from_utf8_lossy(&dom.stdout);
    let picked = attribute(&dom, "picked").unwrap_or("no pick");
    assert!(picked.starts_with("point "), "click at {x},{y}: {picked}");
    for f in ["x", "intensity"] {
        assert!(picked.contains(f), "click at {x},{y}: {picked}");
    }
    eprintln!("click at {x},{y}: {}", &picked[..picked.len().min(120)]);
    (drawn, hues)
}

#[test]
fn the_pump_rooms_kd_map_draws_in_chromium() {
    let Some(e57) = shared("e57_pumpA/pumpAVisualReferenceImage.e57") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let s = |p: &str| d.path().join(p).display().to_string();
    ok(&[
        "reflectance",
        e57.to_str().unwrap(),
        &s("kd.ply"),
        "--self-calibrate",
        "--k-normals",
        "16",
    ]);
    let o = ok(&["view", &s("kd.ply"), &s("kd.html"), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["points"], v["shown"], "{v}");
    let fields: Vec<&str> = v["fields"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|f| f.as_str())
        .collect();
    for f in [
        "intensity",
        "kd",
        "kd_stderr",
        "incidence_deg",
        "range",
        "nx",
    ] {
        assert!(fields.contains(&f), "no {f} in {fields:?}");
    }
    let (drawn, hues) = check_in_browser(&d.path().join("kd.html"), d.path());
    eprintln!(
        "pump room k_d in Chromium: {:.1} % drawn, {hues} hues",
        100.0 * drawn
    );
    assert!(drawn >= 0.05, "{drawn}");
    assert!(hues >= 4, "{hues} hues");
}

#[test]
fn segments_of_a_simulated_scene_draw_in_distinct_colours_and_big_clouds_are_thinned() {
    let d = tempfile::tempdir().unwrap();
    let s = |p: &str| d.path().join(p).display().to_string();
    ok(&["simulate", "--preset", "sculpture", &s("scan.ply")]);
    let o = ok(&[
        "view",
        &s("scan.ply"),
        &s("labels.html"),
        "--field",
        "label",
        "--max-points",
        "30000",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let shown = v["shown"].as_u64().unwrap();
    assert!(shown <= 30_000 && shown > 10_000, "{v}");
    assert!(v["points"].as_u64().unwrap() > 90_000, "{v}");
    let (drawn, hues) = check_in_browser(&d.path().join("labels.html"), d.path());
    eprintln!(
        "sculpture labels in Chromium: {:.1} % drawn, {hues} hues",
        100.0 * drawn
    );
    assert!(drawn >= 0.02 && hues >= 3, "{drawn} {hues}");
}

#[test]
fn bad_requests_fail_cleanly_and_write_nothing() {
    let d = tempfile::tempdir().unwrap();
    let s = |p: &str| d.path().join(p).display().to_string();
    std::fs::write(
        d.path().join("a.csv"),
        "x,y,z,intensity\n0,0,0,0.5\n1,0,0,0.4\n",
    )
    .unwrap();
    for (args, says) in [
        (
            vec!["view", &s("a.csv"), &s("a.html"), "--field", "kd"],
            "no field 'kd'",
        ),
        (
            vec![
                "view",
                &s("a.csv"),
                &s("a.html"),
                "--field",
                "intensity",
                "--max-points",
                "0",
            ],
            "--max-points",
        ),
        (
            vec![
                "view",
                &s("a.csv"),
                &s("nope/a.html"),
                "--field",
                "intensity",
            ],
            "does not exist",
        ),
        (vec!["view", &s("none.csv"), &s("a.html")], "none.csv"),
    ] {
        let o = albedo(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(!d.path().join("a.html").exists());
    }
    // Two points are a page too.
    ok(&["view", &s("a.csv"), &s("a.html"), "--field", "intensity"]);
}
