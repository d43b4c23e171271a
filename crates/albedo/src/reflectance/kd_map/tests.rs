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
fn lambertian_kd_is_recovered_and_grazing_points_are_nan() {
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
    let mut err: Vec<f64> = map
        .kd
        .iter()
        .filter(|v| v.is_finite())
        .map(|&v| (v as f64 / 0.6 - 1.0).abs())
        .collect();
    assert_eq!(err.len(), cloud.len() - grazing);
    err.sort_by(f64::total_cmp);
    let (median, p90) = (err[err.len() / 2], err[err.len() * 9 / 10]);
    assert!(median < 0.005 && p90 < 0.015, "median {median} p90 {p90}");
    // The ripple's typical relative size (±3 %, uniform steps).
    assert!(
        (0.005..0.04).contains(&map.relative_noise),
        "{}",
        map.relative_noise
    );
    assert!(map.ks.iter().all(|v| v.is_nan()));
    for (kd, t) in map.kd.iter().zip(&inc) {
        assert_eq!(kd.is_nan(), *t > 80.0);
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
