use super::*;

#[test]
fn spans_are_percentiles_of_each_segment_s_angles() {
    let theta: Vec<f64> = (0..=100).map(|d| (d as f64).to_radians()).collect();
    let mut segment = vec![0; 101];
    segment[50] = 1;
    segment[0] = NO_SEGMENT;
    let mut y = vec![1.0; 101];
    y[100] = f64::NAN;
    let spans = angle_spans(&segment, 2, (&theta, &y), None);
    assert!((spans[0].pooled - 89.0).abs() < 1.01, "{spans:?}");
    assert_eq!(spans[0].widest_view, spans[0].pooled);
    assert_eq!(spans[1].pooled, 0.0);
}

#[test]
fn a_segment_two_scans_see_at_two_angles_each_is_wide_only_between_them() {
    // Scan 0 sees it at 2–12°, scan 1 at 30–40°: 38° pooled, 10° in each view.
    let theta: Vec<f64> = (2..=12)
        .chain(30..=40)
        .map(|d| (d as f64).to_radians())
        .collect();
    let scan: Vec<u16> = (0..theta.len()).map(|i| u16::from(i > 10)).collect();
    let segment = vec![0; theta.len()];
    let y = vec![1.0; theta.len()];
    let spans = angle_spans(&segment, 1, (&theta, &y), Some(&scan));
    assert!((spans[0].pooled - 36.0).abs() < 1.01, "{spans:?}");
    assert!((spans[0].widest_view - 9.0).abs() < 1.01, "{spans:?}");
}

#[test]
fn a_plane_s_depth_does_not_spread_and_a_sphere_s_does() {
    // A wall 5 m away seen at 0–60°: r = 5 / cos θ. A sphere of radius
    // 1 m at 6 m: θ from 0 to 80° at a range of about 5 m.
    let theta: Vec<f64> = (0..60).map(|d| (d as f64).to_radians()).collect();
    let wall: Vec<f32> = theta.iter().map(|t| (5.0 / t.cos()) as f32).collect();
    let theta_s: Vec<f64> = (0..80).map(|d| (d as f64).to_radians()).collect();
    let sphere: Vec<f32> = theta_s.iter().map(|t| (6.0 - t.cos()) as f32).collect();
    let mut segment = vec![0; 60];
    segment.extend(vec![1; 80]);
    let range: Vec<f32> = wall.into_iter().chain(sphere).collect();
    let angles: Vec<f64> = theta.into_iter().chain(theta_s).collect();
    let y = vec![1.0; range.len()];
    let d = depth_spreads(&segment, 3, (&range, &angles), (&y, None));
    assert!(d[0] < 1e-6, "{d:?}");
    assert!(d[1] > 0.2, "{d:?}");
    assert!(d[2].is_infinite(), "{d:?}");
}

/// A glossy segment (cos³⁰ lobe) whose normals are 0.75° off and whose
/// intensity has 3 % noise, and a matte one with 8 % noise: the lobe's
/// plain spread is over the gate only for its normals' error; the matte
/// one's is noise wherever its curve is flat, and stays over.
#[test]
fn a_steep_lobe_is_not_refused_for_its_normals_error() {
    let lobe = SegmentModel {
        kd: 0.2,
        ks: 0.8,
        shape: 30.0,
        kd_stderr: 0.0,
        ks_stderr: 0.0,
        rms: 0.0,
        samples: 0,
    };
    let matte = SegmentModel {
        ks: 0.0,
        ..lobe.clone()
    };
    let curve = signature_of(0, &lobe);
    let flat = signature_of(1, &matte);
    let (mut segment, mut theta, mut y) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..2000 {
        // Deterministic ±1 patterns standing in for the noise.
        let sign = |m: usize| {
            if (k * 7919 / m).is_multiple_of(2) {
                1.0
            } else {
                -1.0
            }
        };
        let t = (k % 600) as f64 * 0.1;
        let seen = (t + 0.75 * sign(13)).max(0.0).to_radians();
        segment.push(0);
        theta.push(seen);
        y.push(curve.predict(t.to_radians()) * (1.0 + 0.03 * sign(7)));
        segment.push(1);
        theta.push(seen);
        y.push(flat.predict(t.to_radians()) * (1.0 + 0.08 * sign(7)));
    }
    let options = AutoOptions::default();
    let plain = angle_tolerant_spreads(
        &segment,
        &[lobe.clone(), matte.clone()],
        (&theta, &y, None),
        &AutoOptions {
            normal_error_deg: 0.0,
            ..options.clone()
        },
    );
    let tolerant = angle_tolerant_spreads(&segment, &[lobe, matte], (&theta, &y, None), &options);
    assert!(plain[0] > options.max_rms, "{plain:?}");
    assert!(tolerant[0] <= options.max_rms, "{tolerant:?}");
    assert!(tolerant[1] > options.max_rms, "{tolerant:?}");
}
