use super::*;

/// Samples of y = kd cos θ + ks cos^n θ over `angles` (degrees), 2 %
/// deterministic noise.
fn samples(kd: f64, ks: f64, n: f64, angles: std::ops::Range<u32>) -> (Vec<f64>, Vec<f64>) {
    angles
        .flat_map(|a| (0..10).map(move |j| (a, j)))
        .map(|(a, j)| {
            let t = (a as f64 * 0.5).to_radians();
            let e = 1.0 + 0.02 * (((a * 7 + j * 13) % 11) as f64 / 5.0 - 1.0);
            (t, (kd * t.cos() + ks * t.cos().powf(n)) * e)
        })
        .unzip()
}

fn case(parts: &[(f64, f64, f64, std::ops::Range<u32>)]) -> ModelMerge {
    case_with(parts, &Default::default())
}

fn case_with(
    parts: &[(f64, f64, f64, std::ops::Range<u32>)],
    options: &ModelMergeOptions,
) -> ModelMerge {
    let (mut seg, mut theta, mut y) = (Vec::new(), Vec::new(), Vec::new());
    for (s, (kd, ks, n, angles)) in parts.iter().enumerate() {
        let (t, v) = samples(*kd, *ks, *n, angles.clone());
        seg.extend(std::iter::repeat_n(s as i32, t.len()));
        theta.extend(t);
        y.extend(v);
    }
    let adjacency: Vec<(i32, i32, u32)> = (1..parts.len() as i32).map(|b| (b - 1, b, 50)).collect();
    merge_by_model(&seg, parts.len(), (&theta, &y), &adjacency, options)
}

#[test]
fn one_shiny_surface_split_by_angle_becomes_one_segment() {
    // A glossy surface (n = 30) seen over 0–20°, 20–45° and 45–70°.
    let m = case(&[
        (0.3, 0.4, 30.0, 0..40),
        (0.3, 0.4, 30.0, 40..90),
        (0.3, 0.4, 30.0, 90..140),
    ]);
    assert_eq!(m.merges, 2, "{m:?}");
    assert_eq!(m.models.len(), 1);
    let f = &m.models[0];
    assert!(
        (f.kd - 0.3).abs() < 0.01 && (f.ks - 0.4).abs() < 0.05,
        "{f:?}"
    );
    assert!(
        f.shape >= 20.0 && f.shape <= 50.0 && f.kd_stderr > 0.0,
        "{f:?}"
    );
}

#[test]
fn a_rough_surface_fits_the_rough_term_only_where_asked() {
    // Oren–Nayar σ = 0.8 (foliage): k_d (A cos θ + B sin² θ), 0–70°.
    let (a, b) = crate::reflectance::models::OrenNayar::ab(0.8);
    let theta: Vec<f64> = (0..140).map(|k| (k as f64 * 0.5).to_radians()).collect();
    let y: Vec<f64> = theta
        .iter()
        .map(|t| 0.45 * (a * t.cos() + b * t.sin().powi(2)))
        .collect();
    let seg = vec![0; theta.len()];
    let keep = vec![true; theta.len()];
    let rough = &fit_segments(&seg, 1, (&theta, &y), (&keep, true))[0];
    assert_eq!(rough.shape, ROUGH, "{rough:?}");
    assert!((rough.kd - 0.45 * a).abs() < 1e-6, "{rough:?}");
    assert!((rough.ks - 0.45 * b).abs() < 1e-6, "{rough:?}");
    assert!(rough.rms < 1e-6, "{rough:?}");
    // Without it, a lobe stands in for it, and misses.
    let lobe = &fit_segments(&seg, 1, (&theta, &y), (&keep, false))[0];
    assert!(lobe.shape != ROUGH && lobe.rms > 0.01, "{lobe:?}");
}

#[test]
fn a_few_samples_far_below_their_surface_do_not_split_it() {
    // As above, with one sample in 30 at 5 % of its value (a wrong
    // normal at an edge): under plain 1/y² weights each would count as
    // 400 others and bend every fit towards it.
    let (mut seg, mut theta, mut y) = (Vec::new(), Vec::new(), Vec::new());
    for (s, angles) in [0..40u32, 40..90, 90..140].into_iter().enumerate() {
        let (t, mut v) = samples(0.3, 0.4, 30.0, angles);
        for (k, x) in v.iter_mut().enumerate() {
            if k % 30 == 7 {
                *x *= 0.05;
            }
        }
        seg.extend(std::iter::repeat_n(s as i32, t.len()));
        theta.extend(t);
        y.extend(v);
    }
    let adjacency = [(0, 1, 50), (1, 2, 50)];
    let m = merge_by_model(&seg, 3, (&theta, &y), &adjacency, &Default::default());
    assert_eq!(m.merges, 2, "{m:?}");
    let f = &m.models[0];
    // The fit itself still leans a little towards them (k_d 0.26).
    assert!((f.kd - 0.3).abs() < 0.05 && f.ks > 0.25, "{f:?}");
}

#[test]
fn parts_closer_than_a_calibration_can_tell_are_one() {
    // One matte surface whose far part reads 2 % darker (a range or
    // gain error), 1,200 samples a part: the information criterion
    // alone keeps them apart, the equivalence merges them.
    let strict = ModelMergeOptions {
        equivalent_misfit: 0.0,
        ..Default::default()
    };
    let parts = [(0.300, 0.0, 1.0, 0..120), (0.294, 0.0, 1.0, 0..120)];
    assert_eq!(case_with(&parts, &strict).merges, 0);
    let m = case(&parts);
    assert_eq!(m.merges, 1, "{m:?}");
    assert!((m.models[0].kd - 0.297).abs() < 0.002, "{:?}", m.models[0]);
    // A large noisy part does not decide for a small clean one: stone
    // 0.33 (a few samples) beside a 20 %-noisy bronze of k_d 0.30.
    let (mut seg, mut theta, mut y) = (Vec::new(), Vec::new(), Vec::new());
    let (t, v) = samples(0.33, 0.0, 1.0, 0..40);
    seg.extend(std::iter::repeat_n(0, t.len()));
    theta.extend(t);
    y.extend(v);
    let (t, v) = samples(0.30, 0.4, 30.0, 0..140);
    for (k, (t, v)) in t.into_iter().zip(v).enumerate() {
        seg.push(1);
        theta.push(t);
        y.push(v * (1.0 + 0.2 * (((k * 37) % 19) as f64 / 9.0 - 1.0)));
    }
    let m = merge_by_model(&seg, 2, (&theta, &y), &[(0, 1, 50)], &Default::default());
    assert_eq!(m.merges, 0, "{m:?}");
}

#[test]
fn surfaces_that_share_no_angle_are_not_compared() {
    // A plinth's face seen at 8–15° (k_d 0.45) beside the ground at
    // 65–78° (0.25): k_d 0.25 and a broad lobe fit both, so without the
    // angle limit they merge; with it they stay two.
    let parts = [(0.45, 0.0, 1.0, 16..30), (0.25, 0.0, 1.0, 130..156)];
    let unlimited = ModelMergeOptions {
        max_angle_gap_deg: f64::INFINITY,
        ..Default::default()
    };
    assert_eq!(case_with(&parts, &unlimited).merges, 1);
    let m = case(&parts);
    assert_eq!(m.merges, 0, "{m:?}");
    assert_eq!(m.models.len(), 2);
}

#[test]
fn two_materials_of_close_kd_stay_two() {
    // Matte stone 0.33 beside a bronze of k_d 0.30 with a lobe, seen
    // over the same angles; and two matte surfaces 10 % apart.
    let m = case(&[(0.33, 0.0, 1.0, 0..120), (0.30, 0.4, 30.0, 0..120)]);
    assert_eq!(m.merges, 0, "{m:?}");
    let m = case(&[(0.30, 0.0, 1.0, 0..120), (0.33, 0.0, 1.0, 0..120)]);
    assert_eq!(m.merges, 0, "{m:?}");
    assert_eq!(m.models.len(), 2);
}

#[test]
fn the_tabulated_lobes_follow_the_curves_they_stand_for() {
    for n in shapes_for(true) {
        let table = lobe_table(n);
        for d in 0..=9000 {
            let t = (d as f64 / 100.0).to_radians();
            let c = t.cos();
            let exact = if n == ROUGH { 1.0 - c * c } else { c.powf(n) };
            let got = table.value(t);
            assert!(
                (got - exact).abs() <= 1e-5,
                "n {n} at {d} cdeg: {got} against {exact}"
            );
        }
    }
}

#[test]
fn a_region_without_samples_joins_the_neighbour_it_touches_most() {
    // A glossy column (0: k_d 0.14, a lobe, 0–60°) and the asphalt (1:
    // matte 0.05, 20–60°), and a band of asphalt seen past the samples'
    // angle limit (2: its θ NaN) touching the column at its foot (5 edges)
    // and the asphalt along its length (40).
    let (t0, y0) = samples(0.14, 0.3, 30.0, 0..120);
    let (t1, y1) = samples(0.05, 0.0, 1.0, 40..120);
    let band = 300;
    let seg: Vec<i32> = std::iter::repeat_n(0, t0.len())
        .chain(std::iter::repeat_n(1, t1.len()))
        .chain(std::iter::repeat_n(2, band))
        .collect();
    let theta: Vec<f64> = t0
        .iter()
        .chain(&t1)
        .copied()
        .chain(std::iter::repeat_n(f64::NAN, band))
        .collect();
    let y: Vec<f64> = y0
        .iter()
        .chain(&y1)
        .copied()
        .chain(std::iter::repeat_n(0.2, band))
        .collect();
    let adjacency = [(0, 1, 3), (0, 2, 5), (1, 2, 40)];
    let m = merge_by_model(&seg, 3, (&theta, &y), &adjacency, &Default::default());
    assert_eq!(m.remap[2], m.remap[1], "{:?}", m.remap);
    assert_ne!(m.remap[0], m.remap[1], "{:?}", m.remap);
    // Touching the column most, it joins the column.
    let adjacency = [(0, 1, 3), (0, 2, 40), (1, 2, 5)];
    let m = merge_by_model(&seg, 3, (&theta, &y), &adjacency, &Default::default());
    assert_eq!(m.remap[2], m.remap[0], "{:?}", m.remap);
}
