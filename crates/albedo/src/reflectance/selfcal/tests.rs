//! Tests of the self-calibration: the solver on exact data, a simulated
//! street, and the helpers.

use super::solver::non_increasing;
use super::*;

#[cfg(test)]
mod helpers {
    use super::*;

    #[test]
    fn pava_gives_the_closest_non_increasing_sequence() {
        let mut v = vec![3.0, 1.0, 2.0, 0.0];
        non_increasing(&mut v, &[1.0; 4]);
        assert_eq!(v, vec![3.0, 1.5, 1.5, 0.0]);
    }

    #[test]
    fn z_is_held_beyond_the_pinned_ranges_not_extrapolated() {
        // A fit pinned from 2 to 8 m whose penalty carried r^-1 on to 32 m
        // and a rise on below 2 m.
        let range = vec![1.0, 2.0, 4.0, 8.0, 16.0, 32.0];
        let cal = SelfCalibration {
            range_factor: range.iter().map(|r: &f64| 4.0 / r).collect(),
            unpinned_ranges: vec![1.0, 16.0, 32.0],
            range,
            ..Default::default()
        };
        let held = hold_unpinned_ends(cal);
        let z = &held.range_factor;
        assert_eq!(z[0], z[1], "flat below the nearest pinned knot");
        assert_eq!(&z[1..4], &[2.0, 1.0, 0.5], "pinned knots untouched");
        assert!(
            (z[4] - 0.125).abs() < 1e-12 && (z[5] - 0.03125).abs() < 1e-12,
            "{z:?}"
        );
        assert_eq!(held.held_ends, (Some(2.0), Some(8.0)));
        // Nothing to hold where every knot is pinned.
        let all = SelfCalibration {
            range: vec![1.0, 2.0],
            range_factor: vec![1.0, 0.5],
            ..Default::default()
        };
        let same = hold_unpinned_ends(all);
        assert_eq!(
            (same.range_factor, same.held_ends),
            (vec![1.0, 0.5], (None, None))
        );
    }

    #[test]
    fn spearman_of_monotone_pairs_is_one() {
        let a = [1.0, 2.0, 3.0, 4.0, f64::NAN];
        let b = [10.0, 20.0, 25.0, 100.0, 1.0];
        assert!((spearman(&a, &b) - 1.0).abs() < 1e-12);
        assert!((spearman(&a, &[4.0, 3.0, 2.0, 1.0, 0.0]) + 1.0).abs() < 1e-12);
    }
}

#[cfg(test)]
mod recovery {
    use super::*;

    /// A spinning 64-beam scan of a street (ground, two facades, boxes,
    /// spheres and poles of three reflectances) with Z = 400 / (r² + 4) and
    /// Lambertian surfaces. On a plane cos θ = d / r, so within a planar
    /// patch g = cos θ looks exactly like one more power of 1/r in Z (the
    /// patch's ρ absorbs d): the split between Z and g is not pinned down by
    /// planes, and the solver must say so. What it must get is Z's fall.
    #[test]
    fn recovers_a_known_response_from_a_simulated_street() {
        let scene = r#"
[scanner]
type = "spinning"
position = [0, 0, 1.8]
beams = 64
top_deg = 2
bottom_deg = -24.8
azimuth_step_deg = 0.2
range_noise_m = 0.01
intensity_noise = 0.05
quantisation = "float"
max_range_m = 80
[scanner.attenuation]
model = "inverse-square"
a = 400.0
near = 4.0
[[material]]
name = "asphalt"
model = "lambertian"
kd = 0.15
roughness_deg = 1.0
[[material]]
name = "paint"
model = "lambertian"
kd = 0.6
roughness_deg = 1.0
[[material]]
name = "brick"
model = "lambertian"
kd = 0.35
roughness_deg = 1.0
[[object]]
shape = "plane"
material = "asphalt"
position = [0, 0, 0]
normal = [0, 0, 1]
[[object]]
shape = "box"
material = "brick"
position = [0, 9, 5]
size = [120, 2, 10]
[[object]]
shape = "box"
material = "paint"
position = [0, -9, 5]
size = [120, 2, 10]
[[object]]
shape = "box"
material = "brick"
position = [15, 3, 1]
size = [2, 2, 2]
[[object]]
shape = "box"
material = "paint"
position = [-20, -3, 1]
size = [3, 2, 2]
[[object]]
shape = "sphere"
material = "brick"
position = [6, -4, 1.5]
radius = 1.5
[[object]]
shape = "sphere"
material = "paint"
position = [-8, 4, 2]
radius = 2
[[object]]
shape = "cylinder"
material = "asphalt"
position = [12, -6, 3]
radius = 0.8
height = 6
[[object]]
shape = "cylinder"
material = "paint"
position = [-15, 6, 3]
radius = 1.0
height = 6
[[object]]
shape = "sphere"
material = "asphalt"
position = [25, 2, 2]
radius = 2
"#;
        let file = crate::simulate::SceneFile::parse(scene).unwrap();
        let l = file.load().unwrap();
        let sim = crate::simulate::scan(&l.scene, &l.scanner, &l.receiver, 3);
        let (cal, _) = calibrate_scan(&sim.cloud, None, &SelfCalOptions::default()).unwrap();
        let truth = |r: f64| 400.0 / (r * r + 4.0);
        let r_ref = cal.reference_range;
        eprintln!(
            "patches {} points {} ref {r_ref:.1} m",
            cal.patches, cal.points_used
        );
        for (r, z) in cal.range.iter().zip(&cal.range_factor) {
            eprintln!("  Z({r:5.1}) {z:.3}  truth {:.3}", truth(*r) / truth(r_ref));
        }
        for (a, f) in cal.angle_deg.iter().zip(&cal.angle_factor) {
            eprintln!("  g({a:4.0}) {f:.3}  cos {:.3}", a.to_radians().cos());
        }
        eprintln!(
            "  unpinned: {:?} {:?}",
            cal.unpinned_ranges, cal.unpinned_angles
        );
        let z =
            |r: f64| crate::reflectance::attenuation::interpolate(&cal.range, &cal.range_factor, r);
        assert!(
            z(35.0) < 0.25 * z(r_ref),
            "Z(35 m) {} against Z(r_ref) {}",
            z(35.0),
            z(r_ref)
        );
        assert!(z(5.0) > z(r_ref) && z(15.0) < z(r_ref));
        let flagged = cal
            .unpinned_angles
            .iter()
            .filter(|a| a.1 == "seen at about one range only")
            .count();
        assert!(
            flagged >= cal.angle_deg.len() / 2,
            "{:?}",
            cal.unpinned_angles
        );
    }
}

#[cfg(test)]
mod solver {
    use super::*;

    /// Patches whose points spread independently in range and angle: the
    /// fixed-effects solve must return Z and g exactly (noise-free).
    #[test]
    fn independent_range_and_angle_are_recovered() {
        let mut c = PointCloud::default();
        let (mut range, mut inc, mut log_i, mut patch) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut state = 12345u64;
        let mut u = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for p in 0..400u32 {
            let rho = (0.1 + 0.8 * u()).ln();
            for _ in 0..50 {
                let r = 3.0 + 60.0 * u();
                let t = 80.0 * u();
                c.x.push(r);
                c.y.push(0.0);
                c.z.push(0.0);
                range.push(r as f32);
                inc.push(t as f32);
                log_i.push(rho + (100.0 / (r * r + 4.0)).ln() + t.to_radians().cos().ln());
                patch.push(p);
            }
        }
        let o = SelfCalOptions {
            per_ring: false,
            smoothness: 1e-6,
            range_smoothness: Some(1e-9),
            range_knots: Some(12),
            ..Default::default()
        };
        let samples = Samples {
            patch: &patch,
            log_i: &log_i,
            range: &range,
            incidence_deg: &inc,
            ring: None,
            scan: None,
        };
        let cal = solve(&samples, &o).unwrap();
        let truth =
            |r: f64| (100.0 / (r * r + 4.0)) / (100.0 / (cal.reference_range.powi(2) + 4.0));
        for (r, z) in cal.range.iter().zip(&cal.range_factor) {
            assert!(
                (z / truth(*r) - 1.0).abs() < 0.05,
                "Z({r}) {z} vs {}",
                truth(*r)
            );
        }
        for (a, g) in cal.angle_deg.iter().zip(&cal.angle_factor) {
            if *a <= 80.0 {
                assert!(
                    (g / a.to_radians().cos() - 1.0).abs() < 0.05,
                    "g({a}) {g} vs {}",
                    a.to_radians().cos()
                );
            }
        }
    }
}
