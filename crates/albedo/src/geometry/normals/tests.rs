use super::*;
use crate::cloud::{PointCloud, SensorOrigin};
use proptest::prelude::*;

fn plane_cloud(normal: Vector3<f64>, offset: [f64; 3], n: usize) -> PointCloud {
    let (u, v) = crate::geometry::tangent_basis(&normal);
    let side = (n as f64).sqrt() as usize;
    let mut c = PointCloud {
        origin: SensorOrigin::Single([
            offset[0] + 5.0 * normal.x,
            offset[1] + 5.0 * normal.y,
            offset[2] + 5.0 * normal.z,
        ]),
        ..Default::default()
    };
    for a in 0..side {
        for b in 0..side {
            // A slightly irregular grid, so no neighbourhood is degenerate.
            let (s, t) = (
                a as f64 * 0.01 + (b % 3) as f64 * 1e-4,
                b as f64 * 0.01 + (a % 5) as f64 * 1e-4,
            );
            let p = u * s + v * t;
            c.x.push(offset[0] + p.x);
            c.y.push(offset[1] + p.y);
            c.z.push(offset[2] + p.z);
        }
    }
    c
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]
    /// On an exact plane, at any orientation and georeferenced offset,
    /// every normal is the plane's and faces the sensor.
    #[test]
    fn plane_normals_are_exact(theta in 0.0f64..std::f64::consts::PI, phi in 0.0f64..std::f64::consts::TAU, far in prop::bool::ANY, robust in prop::bool::ANY) {
        let normal = Vector3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos());
        let offset = if far { [637_000.0, 849_000.0, 400.0] } else { [1.0, -2.0, 0.5] };
        let cloud = plane_cloud(normal, offset, 400);
        let options = NormalOptions {
            k: Some(12),
            method: if robust { NormalMethod::Robust } else { NormalMethod::Pca },
            ..Default::default()
        };
        let out = estimate_normals(&cloud, &options, &|_| {}).unwrap();
        prop_assert_eq!(out.degenerate, 0);
        for i in 0..cloud.len() {
            let n = Vector3::new(out.nx[i] as f64, out.ny[i] as f64, out.nz[i] as f64);
            let angle = n.dot(&normal).clamp(-1.0, 1.0).acos().to_degrees();
            prop_assert!(angle < 0.05, "point {} angle {}", i, angle);
        }
    }
}

#[test]
fn unknown_origin_is_an_error_unless_unoriented() {
    let mut cloud = plane_cloud(Vector3::z(), [0.0; 3], 100);
    cloud.origin = SensorOrigin::Unknown;
    let e = estimate_normals(&cloud, &NormalOptions::default(), &|_| {}).unwrap_err();
    assert_eq!(e, GeometryError::UnknownOrigin);
    let options = NormalOptions {
        orient: false,
        k: Some(8),
        ..Default::default()
    };
    let out = estimate_normals(&cloud, &options, &|_| {}).unwrap();
    assert!(out.nz.iter().all(|v| v.abs() > 0.9999));
}
