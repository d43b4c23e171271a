//! Presets that replay the paper's experiments, and the material library.
//!
//! The eight materials are plausible 905 nm values, not measurements:
//! diffuse reflectances follow published near-infrared spectra (white
//! polyethylene foam ≈ 0.85–0.9, black foam ≈ 0.05, weathered wood ≈ 0.5,
//! concrete ≈ 0.3–0.4 near 900 nm), and the metals, whose bulk reflectance
//! at 900 nm is high (aluminium ≈ 0.86, copper ≈ 0.96, steel ≈ 0.6), are
//! split into a modest diffuse part and a Blinn–Phong lobe, as the paper's
//! Fig. 7–8 show for sheet metal (higher k_BP for the shiny materials, the
//! grey foam the most absorbent of the foams after black). Each material's
//! `source` line says the same in the scene file and the sidecar.

use super::scene_file::{MaterialSpec, ObjectSpec, ScannerSpec, SceneFile};
use crate::reflectance::Attenuation;

/// One scan of a preset: an output name (without extension) and its scene.
pub struct PresetScan {
    pub name: String,
    pub scene: SceneFile,
}

pub const PRESETS: [&str; 5] = [
    "setup1",
    "setup2",
    "setup2-outdoor",
    "sculpture",
    "two-positions",
];

fn lambertian(name: &str, kd: f64, source: &str) -> MaterialSpec {
    MaterialSpec {
        name: name.into(),
        model: "lambertian".into(),
        kd,
        ks: None,
        n: None,
        m: None,
        b: None,
        sigma: None,
        roughness_deg: 0.5,
        source: Some(source.into()),
    }
}

fn blinn_phong(
    name: &str,
    kd: f64,
    ks: f64,
    n: f64,
    roughness_deg: f64,
    source: &str,
) -> MaterialSpec {
    MaterialSpec {
        model: "blinn-phong".into(),
        ks: Some(ks),
        n: Some(n),
        roughness_deg,
        ..lambertian(name, kd, source)
    }
}

fn oren_nayar(name: &str, kd: f64, sigma: f64, source: &str) -> MaterialSpec {
    MaterialSpec {
        model: "oren-nayar".into(),
        sigma: Some(sigma),
        roughness_deg: 2.0,
        ..lambertian(name, kd, source)
    }
}

/// The eight materials of the library.
pub fn materials() -> Vec<MaterialSpec> {
    vec![
        blinn_phong("aluminium", 0.30, 0.45, 40.0, 1.5, "brushed sheet: bulk 905 nm reflectance ~0.86 split into diffuse 0.30 and a Blinn-Phong lobe (paper Fig. 5, 8)"),
        blinn_phong("copper", 0.32, 0.35, 30.0, 1.0, "sheet: bulk ~0.96 at 900 nm, oxidised surface; diffuse 0.32 plus lobe"),
        blinn_phong("steel", 0.22, 0.30, 25.0, 2.0, "mill-finish sheet: bulk ~0.6 at 900 nm; diffuse 0.22 plus lobe"),
        lambertian("white foam", 0.85, "white polyethylene/polystyrene foam board, ~0.85-0.9 in the near infrared"),
        lambertian("grey foam", 0.25, "grey foam board: the most absorbent after black in the paper's Fig. 7"),
        lambertian("black foam", 0.06, "black foam board: low and flat with view angle (paper Fig. 6)"),
        oren_nayar("wood", 0.50, 0.30, "weathered softwood, ~0.5 near 900 nm; mildly rough"),
        oren_nayar("concrete", 0.35, 0.50, "cast concrete, ~0.3-0.4 near 900 nm; rough"),
    ]
}

/// Extra materials for the outdoor scene.
pub fn outdoor_materials() -> Vec<MaterialSpec> {
    vec![
        oren_nayar(
            "vegetation",
            0.45,
            0.8,
            "green leaves: the near-infrared plateau, ~0.45-0.5 at 905 nm; very rough",
        ),
        oren_nayar(
            "grass",
            0.30,
            0.9,
            "lawn seen at grazing angles, darker than single leaves",
        ),
        blinn_phong(
            "bronze",
            0.40,
            0.25,
            20.0,
            2.0,
            "patinated bronze statue: diffuse 0.40 plus a weak lobe",
        ),
    ]
}

/// An 8-bit line scanner like the paper's SICK LMS-200 on a panning frame.
fn line_scanner(fan: [f64; 3], pan: [f64; 3]) -> ScannerSpec {
    ScannerSpec {
        kind: "line".into(),
        position: [0.0, 0.0, 0.0],
        rotation_deg: [0.0; 3],
        azimuth_deg: None,
        elevation_deg: None,
        fan_deg: Some(fan),
        pan_deg: Some(pan),
        beams: None,
        top_deg: None,
        bottom_deg: None,
        beams_deg: None,
        azimuth_step_deg: None,
        range_noise_m: 0.005,
        intensity_noise: 0.02,
        quantisation: "8bit".into(),
        max_range_m: 30.0,
        dropout: 0.0,
        beam_divergence_mrad: 0.0,
        // Illustrative, after the paper's Fig. 4: a fall that is linear
        // between 4 and 8 m.
        attenuation: Some(Attenuation::Table {
            range: vec![1.6, 4.0, 6.4, 8.0, 12.0, 20.0],
            factor: vec![1.0, 0.92, 0.76, 0.64, 0.46, 0.28],
        }),
    }
}

fn swatch(material: &str, position: [f64; 3], side: f64) -> ObjectSpec {
    ObjectSpec {
        shape: "plane".into(),
        material: material.into(),
        position,
        rotation_deg: None,
        normal: Some([-1.0, 0.0, 0.0]),
        size: Some(vec![side, side]),
        radius: None,
        height: None,
        path: None,
        scale: None,
        label: Some(1),
    }
}

/// A window of scan angles around `deg` of ±`half` at `step`.
fn around(deg: f64, half: f64, step: f64) -> [f64; 3] {
    [deg - half, deg + half, step]
}

/// Setup I: three materials at 1.6–20 m, a target small enough that the
/// view angle varies by 2–3° across it.
fn setup1() -> Vec<PresetScan> {
    let mut out = Vec::new();
    for material in ["aluminium", "grey foam", "wood"] {
        for d in [1.6, 4.0, 6.4, 8.0, 12.0, 20.0] {
            // 2.5° across the swatch.
            let side = 2.0 * d * 1.25f64.to_radians().tan();
            let half_deg = 1.25 * 1.3;
            let step = 0.05;
            out.push(PresetScan {
                name: format!("{}_{}m", material.replace(' ', "_"), d),
                scene: SceneFile {
                    seed: None,
                    scanner: line_scanner(around(0.0, half_deg, step), around(0.0, half_deg, step)),
                    materials: materials(),
                    objects: vec![swatch(material, [d, 0.0, 0.0], side)],
                },
            });
        }
    }
    out
}

/// Setup II: a 0.6 m swatch at 6 m moved sideways so that the view angle
/// runs from 0° to 45° (37.4° is the paper's position E, D_y = 4.59 m).
fn setup2() -> Vec<PresetScan> {
    setup2_of(&materials(), materials())
}

/// Setup II for the outdoor scene's extra materials (vegetation, grass,
/// bronze), so that every material of the sculpture has a signature.
fn setup2_outdoor() -> Vec<PresetScan> {
    let mut all = materials();
    all.extend(outdoor_materials());
    setup2_of(&outdoor_materials(), all)
}

fn setup2_of(swatches: &[MaterialSpec], library: Vec<MaterialSpec>) -> Vec<PresetScan> {
    let mut out = Vec::new();
    for m in swatches {
        for angle in [0.0f64, 10.0, 20.0, 30.0, 37.4, 45.0] {
            let dy = 6.0 * angle.to_radians().tan();
            let half = (0.3 / (6.0f64.hypot(dy) - 0.3)).atan().to_degrees() * 1.4;
            out.push(PresetScan {
                name: format!("{}_{}deg", m.name.replace(' ', "_"), angle),
                scene: SceneFile {
                    seed: None,
                    scanner: line_scanner(around(0.0, half, 0.1), around(angle, half, 0.1)),
                    materials: library.clone(),
                    objects: vec![swatch(&m.name, [6.0, dy, 0.0], 0.6)],
                },
            });
        }
    }
    out
}

fn object(shape: &str, material: &str, position: [f64; 3], label: u32) -> ObjectSpec {
    ObjectSpec {
        shape: shape.into(),
        material: material.into(),
        position,
        rotation_deg: None,
        normal: None,
        size: None,
        radius: None,
        height: None,
        path: None,
        scale: None,
        label: Some(label),
    }
}

/// The label of the sculpture in the `sculpture` preset (the ROC positives).
pub const SCULPTURE_LABEL: u32 = 3;

/// An outdoor sculpture on a concrete foundation, shrubs beneath it, a lawn,
/// a hedge and trees: about 100k points, 3–4 % of them on the sculpture.
fn sculpture() -> Vec<PresetScan> {
    let mut materials = materials();
    materials.extend(outdoor_materials());
    let mut objects = vec![
        ObjectSpec {
            normal: Some([0.0, 0.0, 1.0]),
            ..object("plane", "grass", [0.0, 0.0, 0.0], 1)
        },
        ObjectSpec {
            size: Some(vec![1.6, 1.6, 1.0]),
            ..object("box", "concrete", [8.0, 0.0, 0.5], 2)
        },
        // The sculpture: a body with rounded shoulders, a head and two arms.
        // The head rises out of the shoulders, so that a scanner below sees
        // one continuous surface (on a flat-topped body, the hidden top face
        // would leave the head a separate island in the cloud).
        ObjectSpec {
            radius: Some(0.32),
            height: Some(1.5),
            ..object("cylinder", "bronze", [8.0, 0.0, 1.75], SCULPTURE_LABEL)
        },
        ObjectSpec {
            radius: Some(0.32),
            ..object("sphere", "bronze", [8.0, 0.0, 2.5], SCULPTURE_LABEL)
        },
        ObjectSpec {
            radius: Some(0.22),
            ..object("sphere", "bronze", [8.0, 0.0, 2.94], SCULPTURE_LABEL)
        },
        ObjectSpec {
            size: Some(vec![0.16, 1.3, 0.16]),
            rotation_deg: Some([25.0, 0.0, 0.0]),
            ..object("box", "bronze", [7.9, 0.0, 2.2], SCULPTURE_LABEL)
        },
        // A path of concrete to the foundation.
        ObjectSpec {
            normal: Some([0.0, 0.0, 1.0]),
            size: Some(vec![6.0, 1.2]),
            ..object("plane", "concrete", [4.0, 0.0, 0.005], 7)
        },
        // The hedge behind.
        ObjectSpec {
            size: Some(vec![1.0, 24.0, 2.2]),
            ..object("box", "vegetation", [18.0, 0.0, 1.1], 5)
        },
    ];
    // Shrubs around the foundation.
    for (k, (x, y, r)) in [
        (7.0, -1.3, 0.45),
        (7.1, 1.35, 0.5),
        (8.9, -1.2, 0.4),
        (9.0, 1.25, 0.45),
        (6.6, 0.0, 0.3),
    ]
    .into_iter()
    .enumerate()
    {
        let _ = k;
        objects.push(ObjectSpec {
            radius: Some(r),
            ..object("sphere", "vegetation", [x, y, r * 0.8], 4)
        });
    }
    // Trees: wooden trunks and leafy crowns.
    for (x, y) in [(12.0, -5.0), (13.5, 4.5), (15.0, -1.5)] {
        objects.push(ObjectSpec {
            radius: Some(0.18),
            height: Some(2.4),
            ..object("cylinder", "wood", [x, y, 1.2], 6)
        });
        objects.push(ObjectSpec {
            radius: Some(1.3),
            ..object("sphere", "vegetation", [x, y, 3.4], 6)
        });
    }
    let scanner = ScannerSpec {
        kind: "terrestrial".into(),
        position: [0.0, 0.0, 1.6],
        azimuth_deg: Some([-32.0, 32.0, 0.135]),
        elevation_deg: Some([-22.0, 20.0, 0.135]),
        fan_deg: None,
        pan_deg: None,
        range_noise_m: 0.004,
        quantisation: "16bit".into(),
        max_range_m: 60.0,
        beam_divergence_mrad: 0.3,
        attenuation: Some(Attenuation::InverseSquare {
            a: 40.0,
            near: 20.0,
        }),
        ..line_scanner([0.0, 0.0, 1.0], [0.0, 0.0, 1.0])
    };
    vec![PresetScan {
        name: "sculpture".into(),
        scene: SceneFile {
            seed: None,
            scanner,
            materials,
            objects,
        },
    }]
}

/// Labels of the `two-positions` scene's surfaces.
pub const TWO_POSITIONS_LABELS: [(u32, &str); 5] = [
    (1, "asphalt"),
    (2, "plaster wall"),
    (3, "stone block"),
    (4, "shiny curved object"),
    (5, "foliage"),
];

/// The materials of the `two-positions` scene.
fn street_materials() -> Vec<MaterialSpec> {
    vec![
        oren_nayar(
            "asphalt",
            0.15,
            0.35,
            "road asphalt, ~0.1-0.2 near 905 nm; rough",
        ),
        lambertian("plaster", 0.75, "white-painted plaster wall, matte"),
        oren_nayar(
            "stone",
            0.40,
            0.4,
            "sandstone block, ~0.4 near 900 nm; rough",
        ),
        blinn_phong(
            "painted metal",
            0.30,
            0.35,
            30.0,
            1.5,
            "glossy painted steel: diffuse 0.30 plus a lobe",
        ),
        oren_nayar(
            "foliage",
            0.45,
            0.8,
            "leaves: the near-infrared plateau; very rough",
        ),
    ]
}

/// One street corner scanned from two stations, for `albedo compare` and
/// the joint self-calibration: asphalt, a plaster wall, a stone block, a
/// shiny curved object (a glossy column with a dome) and foliage, 4–25 m
/// from either station. The second station stands 12 m to the side and
/// looks across, so every surface is seen at two ranges and two angles.
fn two_positions() -> Vec<PresetScan> {
    let objects = vec![
        ObjectSpec {
            normal: Some([0.0, 0.0, 1.0]),
            ..object("plane", "asphalt", [0.0, 0.0, 0.0], 1)
        },
        ObjectSpec {
            size: Some(vec![0.3, 24.0, 4.0]),
            ..object("box", "plaster", [21.0, 0.0, 2.0], 2)
        },
        ObjectSpec {
            size: Some(vec![2.0, 2.0, 1.5]),
            ..object("box", "stone", [11.0, 3.0, 0.75], 3)
        },
        ObjectSpec {
            radius: Some(0.6),
            height: Some(2.0),
            ..object("cylinder", "painted metal", [10.0, -3.0, 1.0], 4)
        },
        ObjectSpec {
            radius: Some(0.6),
            ..object("sphere", "painted metal", [10.0, -3.0, 2.0], 4)
        },
        ObjectSpec {
            radius: Some(1.6),
            ..object("sphere", "foliage", [15.0, -7.0, 2.6], 5)
        },
        ObjectSpec {
            radius: Some(0.9),
            ..object("sphere", "foliage", [7.0, 4.5, 0.7], 5)
        },
    ];
    let station = |position: [f64; 3], yaw: f64| ScannerSpec {
        kind: "terrestrial".into(),
        position,
        rotation_deg: [0.0, 0.0, yaw],
        azimuth_deg: Some([-40.0, 40.0, 0.15]),
        elevation_deg: Some([-25.0, 20.0, 0.15]),
        fan_deg: None,
        pan_deg: None,
        range_noise_m: 0.004,
        quantisation: "16bit".into(),
        max_range_m: 40.0,
        beam_divergence_mrad: 0.3,
        attenuation: Some(Attenuation::InverseSquare {
            a: 40.0,
            near: 20.0,
        }),
        ..line_scanner([0.0, 0.0, 1.0], [0.0, 0.0, 1.0])
    };
    [
        ("station1", station([0.0, 0.0, 1.6], 0.0)),
        ("station2", station([6.0, -12.0, 1.6], 63.0)),
    ]
    .into_iter()
    .map(|(name, scanner)| PresetScan {
        name: name.into(),
        scene: SceneFile {
            seed: None,
            scanner,
            materials: street_materials(),
            objects: objects.clone(),
        },
    })
    .collect()
}

/// The scans of a preset, or None for an unknown name.
pub fn preset(name: &str) -> Option<Vec<PresetScan>> {
    match name {
        "setup1" => Some(setup1()),
        "setup2" => Some(setup2()),
        "setup2-outdoor" => Some(setup2_outdoor()),
        "sculpture" => Some(sculpture()),
        "two-positions" => Some(two_positions()),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate::scan;

    #[test]
    fn every_preset_loads() {
        for name in PRESETS {
            for p in preset(name).unwrap() {
                p.scene
                    .load()
                    .unwrap_or_else(|e| panic!("{name}/{}: {e}", p.name));
            }
        }
        assert_eq!(preset("setup1").unwrap().len(), 18);
        assert_eq!(preset("setup2").unwrap().len(), 48);
        assert_eq!(preset("setup2-outdoor").unwrap().len(), 18);
        assert_eq!(materials().len(), 8);
    }

    #[test]
    fn setup1_view_angle_varies_by_two_to_three_degrees() {
        for p in preset("setup1").unwrap().iter().step_by(5) {
            let l = p.scene.load().unwrap();
            let sim = scan(&l.scene, &l.scanner, &l.receiver, 1);
            let inc = &sim.cloud.field("incidence_true_deg").unwrap().data;
            let max = (0..inc.len()).map(|i| inc.get_f64(i)).fold(0.0, f64::max);
            assert!(
                sim.cloud.len() > 500,
                "{}: {} points",
                p.name,
                sim.cloud.len()
            );
            // Half-width 1.25° each way: up to ~1.8° at the corners.
            assert!((1.0..2.0).contains(&max), "{}: max incidence {max}", p.name);
        }
    }

    #[test]
    fn the_sculpture_scene_has_about_100k_points_3_to_4_percent_sculpture() {
        let p = &preset("sculpture").unwrap()[0];
        let l = p.scene.load().unwrap();
        let sim = scan(&l.scene, &l.scanner, &l.receiver, 1);
        let n = sim.cloud.len();
        let label = &sim.cloud.field("label").unwrap().data;
        let on = (0..n)
            .filter(|&i| label.get_f64(i) == SCULPTURE_LABEL as f64)
            .count();
        let share = on as f64 / n as f64;
        eprintln!(
            "sculpture preset: {n} points, {on} on the sculpture ({:.2} %)",
            share * 100.0
        );
        assert!((80_000..=120_000).contains(&n), "{n} points");
        assert!((0.03..=0.04).contains(&share), "sculpture share {share}");
    }
}
