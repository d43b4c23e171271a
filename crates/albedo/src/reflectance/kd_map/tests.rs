use super::*;
use crate::reflectance::models::{BlinnPhong, Lambertian};
use crate::{FieldData, Intensity, SensorOrigin};

/// A sphere of radius 1 at (4, 0, 0) seen from the origin, with
/// `I = Z(r) · (k_d cos θ + k_s cos^20 θ)` times a deterministic ±3 %
/// ripple, and the exact range and incidence of each point.
fn sphere(kd: f64, ks: f64) -> (PointCloud, Vec<f32>, Vec<f32>) {
    let att = Attenuation::InverseSquare { a: 4.0, near: 1.0 };
    let mut c = PointCloud::default();
    let (mut range, mut inc, mut raw) = (Vec::new(), Vec::new(), Vec::new());
    let centre = [4.0, 0.0, 0.0];
    for a in 0..120 {
        for b in 0..120 {
            // Directions within the sphere's angular radius (14.48°).
            let (az, el) = (
                (a as f64 - 59.5) * 0.24f64.to_radians(),
                (b as f64 - 59.5) * 0.24f64.to_radians(),
            );
            let d = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()];
            // Ray-sphere: |t d − c|² = 1.
            let dc = d[0] * centre[0];
            let disc = dc * dc - (16.0 - 1.0);
            if disc < 0.0 {
                continue;
            }
            let t = dc - disc.sqrt();
            let p = [t * d[0], t * d[1], t * d[2]];
            let n = [p[0] - 4.0, p[1], p[2]];
            let cos = -(n[0] * d[0] + n[1] * d[1] + n[2] * d[2]);
            let ripple = 1.0 + 0.03 * (((a * 7 + b * 13) % 11) as f64 / 5.0 - 1.0);
            let value = att.evaluate(t) * (kd * cos + ks * cos.powi(20)) * ripple;
            c.x.push(p[0]);
            c.y.push(p[1]);
            c.z.push(p[2]);
            range.push(t as f32);
            inc.push(cos.clamp(-1.0, 1.0).acos().to_degrees() as f32);
            raw.push(value as f32);
        }
    }
    c.intensity = Some(Intensity::from_raw("intensity", &FieldData::F32(raw)));
    c.origin = SensorOrigin::Single([0.0; 3]);
    (c, range, inc)
}

#[test]
fn lambertian_kd_is_recovered_and_limb_points_take_their_neighbours_fit() {
    let (cloud, range, inc) = sphere(0.6, 0.0);
    let att = Attenuation::InverseSquare { a: 4.0, near: 1.0 };
    let options = KdOptions {
        basis: Basis::new(&Lambertian, &[]),
        ..Default::default()
    };
    let map = kd_map(&cloud, &range, &inc, &att, &options, &|_| {});
    let grazing = inc.iter().filter(|t| **t > 80.0).count();
    assert!(grazing > 0);
    assert_eq!(map.grazing, grazing);
    // The limb lies beside the mapped sphere: most of its points are
    // filled (the outermost, whose mapped neighbours all lie to one side
    // beyond twice their own reach, stay NaN).
    assert!(
        3 * map.grazing_filled >= 2 * grazing,
        "{} of {grazing}",
        map.grazing_filled
    );
    assert_eq!(map.with_kd, cloud.len() - grazing + map.grazing_filled);
    let errors = |limb: bool| -> Vec<f64> {
        let mut e: Vec<f64> = map
            .kd
            .iter()
            .zip(&inc)
            .filter(|(v, t)| (**t > 80.0) == limb && v.is_finite())
            .map(|(&v, _)| (v as f64 / 0.6 - 1.0).abs())
            .collect();
        e.sort_by(f64::total_cmp);
        e
    };
    let err = errors(false);
    let (median, p90) = (err[err.len() / 2], err[err.len() * 9 / 10]);
    assert!(median < 0.005 && p90 < 0.015, "median {median} p90 {p90}");
    // The limb's k_d comes from its neighbours' returns, not its own.
    let limb = errors(true);
    assert!(
        limb[limb.len() / 2] < 0.01,
        "limb median {}",
        limb[limb.len() / 2]
    );
    assert!(
        limb.iter().all(|e| *e < 0.05),
        "limb worst {:?}",
        limb.last()
    );
    // The ripple's typical relative size (±3 %, uniform steps).
    assert!(
        (0.005..0.04).contains(&map.relative_noise),
        "{}",
        map.relative_noise
    );
    assert!(map.ks.iter().all(|v| v.is_nan()));
}

#[test]
fn a_far_grazing_floor_stays_nan_beyond_its_mapped_edge() {
    // A Lambertian floor 1.6 m below the scanner, seen 3–40° down: past
    // 9.2 m it is seen above 80°.
    let att = Attenuation::InverseSquare { a: 4.0, near: 1.0 };
    let mut c = PointCloud::default();
    let (mut range, mut inc, mut raw) = (Vec::new(), Vec::new(), Vec::new());
    for a in 0..81 {
        for b in 0..75 {
            let (az, el) = (
                (a as f64 * 0.5 - 20.0).to_radians(),
                (3.0 + b as f64 * 0.5f64).to_radians(),
            );
            let t = 1.6 / el.sin();
            c.x.push(t * el.cos() * az.cos());
            c.y.push(t * el.cos() * az.sin());
            c.z.push(-1.6);
            range.push(t as f32);
            let theta = 90.0 - el.to_degrees();
            inc.push(theta as f32);
            raw.push((att.evaluate(t) * 0.3 * theta.to_radians().cos()) as f32);
        }
    }
    c.intensity = Some(Intensity::from_raw("intensity", &FieldData::F32(raw)));
    c.origin = SensorOrigin::Single([0.0; 3]);
    let options = KdOptions {
        basis: Basis::new(&Lambertian, &[]),
        ..Default::default()
    };
    let map = kd_map(&c, &range, &inc, &att, &options, &|_| {});
    assert_eq!(map.grazing, inc.iter().filter(|t| **t > 80.0).count());
    assert!(
        map.grazing_filled < map.grazing / 4,
        "{} of {}",
        map.grazing_filled,
        map.grazing
    );
    for ((kd, &t), &r) in map.kd.iter().zip(&inc).zip(&range) {
        if t <= 80.0 {
            assert!((*kd as f64 / 0.3 - 1.0).abs() < 0.01, "{kd} at {t}°");
        } else if r > 15.0 {
            assert!(kd.is_nan(), "{kd} at {r} m");
        } else if kd.is_finite() {
            assert!((*kd as f64 / 0.3 - 1.0).abs() < 0.02, "{kd} at {t}°");
        }
    }
}

#[test]
fn blinn_phong_ks_is_fitted_only_where_the_angles_allow() {
    let (cloud, range, inc) = sphere(0.4, 0.25);
    let att = Attenuation::InverseSquare { a: 4.0, near: 1.0 };
    // A 1 m sphere's 20 nearest points span only ~2.5° of incidence: k_s
    // needs a wider neighbourhood.
    let options = KdOptions {
        k: 80,
        basis: Basis::new(&BlinnPhong, &[20.0]),
        bilateral: false,
        ..Default::default()
    };
    let map = kd_map(&cloud, &range, &inc, &att, &options, &|_| {});
    let fitted: Vec<usize> = (0..cloud.len())
        .filter(|&i| map.ks[i].is_finite())
        .collect();
    assert!(
        fitted.len() > cloud.len() / 20,
        "{} of {}",
        fitted.len(),
        cloud.len()
    );
    let mut ks: Vec<f32> = fitted.iter().map(|&i| map.ks[i]).collect();
    let mut kd: Vec<f32> = fitted.iter().map(|&i| map.kd[i]).collect();
    ks.sort_by(f32::total_cmp);
    kd.sort_by(f32::total_cmp);
    let (ks_med, kd_med) = (ks[ks.len() / 2], kd[kd.len() / 2]);
    assert!((ks_med - 0.25).abs() < 0.03, "ks {ks_med}");
    assert!((kd_med - 0.4).abs() < 0.02, "kd {kd_med}");
    // Past ~50° cos^20 θ is invisible: no k_s there.
    for (ks, t) in map.ks.iter().zip(&inc) {
        if *t > 55.0 {
            assert!(ks.is_nan(), "ks {ks} at {t}°");
        }
    }
}

/// The sphere's true normals as the cloud's `nx ny nz` (outward from it).
fn with_normals(c: &mut PointCloud, turn_grazing: Option<&[f32]>) {
    let n = c.len();
    let (mut nx, mut ny, mut nz) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..n {
        let mut v = [c.x[i] - 4.0, c.y[i], c.z[i]];
        // A normal 90° off its surface's: as if the point lay on another one.
        if turn_grazing.is_some_and(|inc| inc[i] > 80.0) {
            v = [v[1], -v[0], 0.0];
        }
        let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-12);
        nx.push((v[0] / len) as f32);
        ny.push((v[1] / len) as f32);
        nz.push((v[2] / len) as f32);
    }
    c.set_field("nx", FieldData::F32(nx));
    c.set_field("ny", FieldData::F32(ny));
    c.set_field("nz", FieldData::F32(nz));
}

/// The sphere with its grazing returns reading `gain` times high, as a
/// limb's do where the footprint's other rays meet a surface behind it.
fn sphere_with_bright_limb(gain: f32) -> (PointCloud, Vec<f32>, Vec<f32>) {
    let (mut c, range, inc) = sphere(0.6, 0.0);
    let raw: Vec<f32> = (0..c.len())
        .map(|i| {
            let v = c.intensity.as_ref().map_or(0.0, |t| t.values[i]);
            if inc[i] > 80.0 {
                v * gain
            } else {
                v
            }
        })
        .collect();
    c.intensity = Some(Intensity::from_raw("intensity", &FieldData::F32(raw)));
    (c, range, inc)
}

#[test]
fn a_limb_reading_high_takes_its_neighbours_fit_but_not_across_normals() {
    let att = Attenuation::InverseSquare { a: 4.0, near: 1.0 };
    let options = KdOptions {
        basis: Basis::new(&Lambertian, &[]),
        ..Default::default()
    };
    // Six times high: its own k_d six times its neighbours', within the
    // darker bound (10×), beyond the brighter one (3×).
    let (mut c, range, inc) = sphere_with_bright_limb(6.0);
    with_normals(&mut c, None);
    let map = kd_map(&c, &range, &inc, &att, &options, &|_| {});
    let mut filled: Vec<f32> = (0..c.len())
        .filter(|&i| inc[i] > 80.0)
        .filter_map(|i| map.kd.get(i).copied().filter(|v| v.is_finite()))
        .collect();
    assert!(
        filled.len() * 2 >= map.grazing,
        "{} of {}",
        filled.len(),
        map.grazing
    );
    let med = median(&mut filled);
    assert!((med / 0.6 - 1.0).abs() < 0.02, "{med}");
    // The same points with normals 90° off their neighbours': no neighbour
    // lies on their surface, so none is filled.
    let (mut c, range, inc) = sphere_with_bright_limb(6.0);
    with_normals(&mut c, Some(&inc));
    let map = kd_map(&c, &range, &inc, &att, &options, &|_| {});
    assert_eq!(map.grazing_filled, 0);
}

/// A polished sphere (a Beckmann lobe, B 0.15: far steeper than the
/// default's n = 20) of radius 0.35 m seen from 9 m, as a terrestrial
/// scanner samples it (0.09°, 2 % noise), with the simulator's exact
/// range and incidence.
fn polished_sphere() -> (PointCloud, Vec<f32>, Vec<f32>) {
    let scene = r#"
seed = 5
[scanner]
type = "terrestrial"
position = [0.0, 0.0, 1.0]
azimuth_deg = [-3.0, 3.0, 0.09]
elevation_deg = [-3.0, 3.0, 0.09]
range_noise_m = 0.0
intensity_noise = 0.02
quantisation = "16bit"
max_range_m = 50.0
dropout = 0.0
[scanner.attenuation]
model = "power"
a = 25.0
b = 2.0
[[material]]
name = "bronze"
model = "beckmann"
kd = 0.50
ks = 0.30
B = 0.15
[[object]]
shape = "sphere"
material = "bronze"
position = [9.0, 0.0, 1.0]
radius = 0.35
"#;
    let file = crate::simulate::SceneFile::parse(scene).unwrap();
    let l = file.load().unwrap();
    let cloud = crate::simulate::scan(&l.scene, &l.scanner, &l.receiver, 5).cloud;
    let column = |name: &str| -> Vec<f32> {
        let f = cloud.field(name).unwrap();
        (0..cloud.len()).map(|i| f.data.get_f64(i) as f32).collect()
    };
    let (range, inc) = (column("range_true"), column("incidence_true_deg"));
    (cloud, range, inc)
}

#[test]
fn a_highlight_steeper_than_the_default_lobe_is_fitted_under_a_steeper_one() {
    let (cloud, range, inc) = polished_sphere();
    let att = Attenuation::Power { a: 25.0, b: 2.0 };
    let map = kd_map(&cloud, &range, &inc, &att, &KdOptions::default(), &|_| {});
    let core: Vec<usize> = (0..cloud.len()).filter(|&i| inc[i] < 20.0).collect();
    assert!(core.len() > 100, "{} points below 20°", core.len());
    // Under the default lobe alone 22 of these 222 points were NaN.
    let unfitted = core.iter().filter(|&&i| map.kd[i].is_nan()).count();
    assert!(
        20 * unfitted <= core.len(),
        "{unfitted} of {} NaN",
        core.len()
    );
    // The default lobe leaves the highlight in k_d (it reads up to
    // several times 0.5 there); the steeper lobe takes it out, and no
    // point reads far below the truth.
    let lowest = core
        .iter()
        .map(|&i| map.kd[i])
        .filter(|v| v.is_finite())
        .fold(f32::INFINITY, f32::min);
    assert!(lowest > 0.4, "lowest k_d {lowest} against 0.5");
}

#[test]
fn a_crease_takes_its_bilateral_centre_from_its_neighbours_on_a_surface() {
    // A band across the sphere where two surfaces would meet: its normals,
    // fitted across both, lean 12° off (its incidence reads 12° too
    // large), and its neighbourhoods are no plane (planarity 0.3).
    let (mut c, range, mut inc) = sphere(0.6, 0.0);
    let band: Vec<usize> = (0..c.len())
        .filter(|&i| c.y[i].abs() < 0.025 && inc[i] < 50.0)
        .collect();
    let core: Vec<usize> = band
        .iter()
        .copied()
        .filter(|&i| c.y[i].abs() < 0.01)
        .collect();
    for &i in &band {
        inc[i] += 12.0;
    }
    let att = Attenuation::InverseSquare { a: 4.0, near: 1.0 };
    let options = KdOptions {
        basis: Basis::new(&Lambertian, &[]),
        ..Default::default()
    };
    let median_error = |map: &KdMap| {
        let mut e: Vec<f64> = core
            .iter()
            .filter_map(|&i| map.kd.get(i).copied().filter(|v| v.is_finite()))
            .map(|v| (v as f64 / 0.6 - 1.0).abs())
            .collect();
        e.sort_by(f64::total_cmp);
        e.get(e.len() / 2).copied().unwrap_or(f64::NAN)
    };
    // Without planarity the band's own wrong incidence sets its centre.
    let before = median_error(&kd_map(&c, &range, &inc, &att, &options, &|_| {}));
    let planarity: Vec<f32> = (0..c.len())
        .map(|i| if band.contains(&i) { 0.3 } else { 0.95 })
        .collect();
    c.set_field("planarity", FieldData::F32(planarity));
    let after = median_error(&kd_map(&c, &range, &inc, &att, &options, &|_| {}));
    assert!(core.len() > 50, "{} core points", core.len());
    assert!(before > 0.05, "without planarity the band reads {before}");
    // Its own return still counts a little (12 % → about 4 %).
    assert!(
        after < 0.06 && after < before / 2.0,
        "with it {after} (before {before})"
    );
}
