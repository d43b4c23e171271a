//! Normal and incidence-angle accuracy on synthetic geometry with known
//! normals, sampled like a terrestrial scanner: a 0.1° angular step at
//! 3–12 m and a range noise of σ = 4 mm.
//!
//! Targets (issue 3): away from edges, on planes and spheres, with default
//! settings, the median angle error is ≤ 1° and the 95th percentile ≤ 3°, for
//! the normal and for the incidence angle. Near a box edge the robust method
//! stays within 2° where plain PCA does not.

use albedo::geometry::{estimate_normals, range_and_incidence, NormalMethod, NormalOptions};
use albedo::{FieldData, Intensity, PointCloud, SensorOrigin};

/// xorshift64* with Box–Muller: deterministic, no dependency.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

type V3 = [f64; 3];

fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

fn normalize(a: V3) -> V3 {
    scale(a, 1.0 / dot(a, a).sqrt())
}

fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// What a ray hit: distance, true normal, and whether the hit counts as
/// "away from edges" for the accuracy statistics.
struct Hit {
    t: f64,
    normal: V3,
    interior: bool,
}

/// Scans `hit` over the azimuth/elevation window (degrees) at a 0.1° step
/// from a scanner at the origin.
fn scan(
    az: (f64, f64),
    el: (f64, f64),
    seed: u64,
    hit: impl Fn(V3) -> Option<Hit>,
) -> (PointCloud, Vec<V3>, Vec<bool>) {
    const STEP: f64 = 0.1;
    const SIGMA: f64 = 0.004;
    let mut rng = Rng(seed);
    let mut cloud = PointCloud {
        origin: SensorOrigin::Single([0.0; 3]),
        ..Default::default()
    };
    let (mut truth, mut interior) = (Vec::new(), Vec::new());
    let mut a = az.0;
    while a <= az.1 {
        let mut e = el.0;
        while e <= el.1 {
            let (ar, er) = (a.to_radians(), e.to_radians());
            let d = [er.cos() * ar.cos(), er.cos() * ar.sin(), er.sin()];
            if let Some(h) = hit(d) {
                let t = h.t + SIGMA * rng.normal();
                cloud.x.push(d[0] * t);
                cloud.y.push(d[1] * t);
                cloud.z.push(d[2] * t);
                truth.push(h.normal);
                interior.push(h.interior);
            }
            e += STEP;
        }
        a += STEP;
    }
    let n = cloud.len();
    cloud.intensity = Some(Intensity::from_raw(
        "intensity",
        &FieldData::F32(vec![0.5; n]),
    ));
    (cloud, truth, interior)
}

/// A square plate of half-size `half` centred at `c` with unit normal `n`
/// (facing the scanner); "interior" is `margin` inside its border.
fn plate(c: V3, n: V3, half: f64, margin: f64) -> impl Fn(V3) -> Option<Hit> {
    let u = normalize(cross(n, [0.0, 0.0, 1.0]));
    let v = cross(n, u);
    move |d| {
        let denom = dot(d, n);
        if denom.abs() < 1e-9 {
            return None;
        }
        let t = dot(c, n) / denom;
        let local = sub(scale(d, t), c);
        let (x, y) = (dot(local, u), dot(local, v));
        (t > 0.0 && x.abs() <= half && y.abs() <= half).then(|| Hit {
            t,
            normal: n,
            interior: x.abs() < half - margin && y.abs() < half - margin,
        })
    }
}

fn sphere(c: V3, r: f64) -> impl Fn(V3) -> Option<Hit> {
    move |d| {
        let b = dot(d, c);
        let disc = b * b - (dot(c, c) - r * r);
        if disc < 0.0 {
            return None;
        }
        let t = b - disc.sqrt();
        let n = normalize(sub(scale(d, t), c));
        // Away from the silhouette: incidence below 70°.
        let incidence = (-dot(n, d)).acos().to_degrees();
        Some(Hit {
            t,
            normal: n,
            interior: incidence < 70.0,
        })
    }
}

fn angle_deg(a: V3, b: V3) -> f64 {
    (dot(a, b).abs() / (dot(a, a) * dot(b, b)).sqrt())
        .min(1.0)
        .acos()
        .to_degrees()
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

struct Errors {
    normal: Vec<f64>,
    incidence: Vec<f64>,
    invalid: usize,
    facing_away: usize,
}

fn measure(cloud: &PointCloud, truth: &[V3], keep: &[bool], options: &NormalOptions) -> Errors {
    let normals = estimate_normals(cloud, options, &|_| {}).unwrap();
    let ri = range_and_incidence(cloud, &normals);
    let mut e = Errors {
        normal: Vec::new(),
        incidence: Vec::new(),
        invalid: 0,
        facing_away: ri.facing_away,
    };
    for i in 0..cloud.len() {
        if !keep[i] {
            continue;
        }
        let n = [
            normals.nx[i] as f64,
            normals.ny[i] as f64,
            normals.nz[i] as f64,
        ];
        if n[0].is_nan() {
            e.invalid += 1;
            continue;
        }
        e.normal.push(angle_deg(n, truth[i]));
        let ray = normalize([cloud.x[i], cloud.y[i], cloud.z[i]]);
        let true_incidence = angle_deg(ray, truth[i]);
        e.incidence
            .push((ri.incidence_deg[i] as f64 - true_incidence).abs());
    }
    e
}

fn assert_targets(name: &str, e: &mut Errors) {
    assert!(
        e.normal.len() > 500,
        "{name}: only {} interior points",
        e.normal.len()
    );
    assert_eq!(e.invalid, 0, "{name}: interior points without a normal");
    assert_eq!(e.facing_away, 0, "{name}: normals must all face the sensor");
    let (m, p95) = (
        percentile(&mut e.normal, 0.5),
        percentile(&mut e.normal, 0.95),
    );
    let (im, ip95) = (
        percentile(&mut e.incidence, 0.5),
        percentile(&mut e.incidence, 0.95),
    );
    eprintln!(
        "{name}: {} points, normal error median {m:.2}° p95 {p95:.2}°, incidence error median {im:.2}° p95 {ip95:.2}°",
        e.normal.len()
    );
    assert!(
        m <= 1.0 && p95 <= 3.0,
        "{name}: normal error median {m:.2}° p95 {p95:.2}°"
    );
    assert!(
        im <= 1.0 && ip95 <= 3.0,
        "{name}: incidence error median {im:.2}° p95 {ip95:.2}°"
    );
}

#[test]
fn planes_at_several_tilts_and_distances_meet_the_targets() {
    planes_meet_the_targets(&NormalOptions::default(), "");
}

/// `albedo normals --fast-adaptive`: the adaptive sizes above 47 from
/// cells of points.
#[test]
fn fast_adaptive_normals_meet_the_targets_on_planes_and_spheres() {
    let fast = NormalOptions {
        cells_for_large_sizes: true,
        ..Default::default()
    };
    planes_meet_the_targets(&fast, " (fast adaptive)");
    spheres_meet(&fast, " (fast adaptive)");
}

fn planes_meet_the_targets(options: &NormalOptions, tag: &str) {
    // (distance m, tilt about the vertical axis in degrees, plate half-size m)
    for (k, (dist, tilt, half)) in [
        (3.0f64, 0.0f64, 0.3f64),
        (6.0, 30.0, 0.5),
        (9.0, 45.0, 0.7),
        (12.0, 60.0, 0.9),
    ]
    .into_iter()
    .enumerate()
    {
        let t: f64 = f64::to_radians(tilt);
        let n = [-t.cos(), t.sin(), 0.0];
        let c = [dist, 0.0, 0.0];
        let span = f64::atan(half / dist).to_degrees() * 1.05;
        let (cloud, truth, interior) = scan(
            (-span, span),
            (-span, span),
            7 + k as u64,
            plate(c, n, half, 0.15),
        );
        let mut e = measure(&cloud, &truth, &interior, options);
        assert_targets(&format!("plane at {dist} m tilted {tilt}°{tag}"), &mut e);
    }
}

#[test]
fn spheres_meet_the_targets() {
    spheres_meet(&NormalOptions::default(), "");
}

fn spheres_meet(options: &NormalOptions, tag: &str) {
    for (k, (dist, r)) in [(4.0f64, 0.5f64), (8.0, 1.0)].into_iter().enumerate() {
        let c = [dist, 0.0, 0.0];
        let span = f64::asin(r / dist).to_degrees() * 1.02;
        let (cloud, truth, interior) =
            scan((-span, span), (-span, span), 99 + k as u64, sphere(c, r));
        let mut e = measure(&cloud, &truth, &interior, options);
        assert_targets(&format!("sphere r {r} m at {dist} m{tag}"), &mut e);
    }
}

/// Two faces of a box meeting at a vertical edge that points at the scanner.
fn box_corner(dist: f64) -> impl Fn(V3) -> Option<Hit> {
    // Faces: normals (-1,-1,0)/√2 and (-1,1,0)/√2 through the corner at (dist,0,0).
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let faces = [[-s, -s, 0.0], [-s, s, 0.0]];
    move |d| {
        let mut best: Option<Hit> = None;
        for (f, n) in faces.iter().enumerate() {
            let denom = dot(d, *n);
            if denom >= 0.0 {
                continue;
            }
            let t = dot([dist, 0.0, 0.0], *n) / denom;
            let p = scale(d, t);
            // Face f extends away from the edge on its own side (y < 0 for face 0).
            let side = if f == 0 { -p[1] } else { p[1] };
            if !(0.0..=0.8).contains(&side) || p[2].abs() > 0.5 {
                continue;
            }
            if best.as_ref().is_none_or(|b| t < b.t) {
                // "interior" here marks the band 1–3 cm from the edge.
                let edge_distance = side / s;
                best = Some(Hit {
                    t,
                    normal: *n,
                    interior: (0.01..0.03).contains(&edge_distance) && p[2].abs() < 0.3,
                });
            }
        }
        best
    }
}

#[test]
fn robust_normals_hold_near_a_box_edge_where_pca_does_not() {
    let dist = 5.0;
    let (cloud, truth, near_edge) = scan((-6.0, 6.0), (-4.0, 4.0), 5, box_corner(dist));
    // Plain PCA with a fixed, common k; the robust method with its defaults.
    let pca = NormalOptions {
        k: Some(30),
        ..Default::default()
    };
    let robust = NormalOptions {
        method: NormalMethod::Robust,
        ..Default::default()
    };
    let mut ep = measure(&cloud, &truth, &near_edge, &pca);
    let mut er = measure(&cloud, &truth, &near_edge, &robust);
    assert!(
        er.normal.len() > 200,
        "{} points near the edge",
        er.normal.len()
    );
    let (pm, p90) = (
        percentile(&mut ep.normal, 0.5),
        percentile(&mut ep.normal, 0.9),
    );
    let (rm, r90) = (
        percentile(&mut er.normal, 0.5),
        percentile(&mut er.normal, 0.9),
    );
    eprintln!("1–3 cm from a box edge: PCA median {pm:.2}° p90 {p90:.2}°; robust median {rm:.2}° p90 {r90:.2}°");
    assert!(
        rm <= 1.0 && r90 <= 2.0,
        "robust: median {rm:.2}° p90 {r90:.2}°"
    );
    assert!(pm > 5.0, "PCA should fail here (median {pm:.2}°)");
    // Adaptive PCA (the default) is no help right at an edge; `auto`
    // switches to the robust fit there.
    let mut ea = measure(&cloud, &truth, &near_edge, &NormalOptions::default());
    let am = percentile(&mut ea.normal, 0.5);
    let auto = NormalOptions {
        method: NormalMethod::Auto,
        ..Default::default()
    };
    let mut ed = measure(&cloud, &truth, &near_edge, &auto);
    let (dm, d90) = (
        percentile(&mut ed.normal, 0.5),
        percentile(&mut ed.normal, 0.9),
    );
    eprintln!("near the edge: adaptive PCA median {am:.2}°; auto median {dm:.2}° p90 {d90:.2}°");
    assert!(am > 2.0);
    assert!(
        dm <= 1.0 && d90 <= 2.5,
        "auto: median {dm:.2}° p90 {d90:.2}°"
    );
}

/// A vertical cylinder of radius `r` about (c, 0, z), `half` high each way.
fn column(c: f64, r: f64, half: f64) -> impl Fn(V3) -> Option<Hit> {
    move |d| {
        // |(t dx − c, t dy)|² = r² in the horizontal plane.
        let (a, b) = (d[0] * d[0] + d[1] * d[1], -2.0 * c * d[0]);
        let disc = b * b - 4.0 * a * (c * c - r * r);
        if a <= 0.0 || disc < 0.0 {
            return None;
        }
        let t = (-b - disc.sqrt()) / (2.0 * a);
        let p = scale(d, t);
        (p[2].abs() <= half).then(|| Hit {
            t,
            normal: normalize([p[0] - c, p[1], 0.0]),
            interior: p[2].abs() < half - 0.1,
        })
    }
}

/// The median signed incidence error (degrees) of points seen at 40–70°.
fn flank_incidence_bias(
    cloud: &PointCloud,
    truth: &[V3],
    keep: &[bool],
    options: &NormalOptions,
) -> f64 {
    let normals = estimate_normals(cloud, options, &|_| {}).unwrap();
    let ri = range_and_incidence(cloud, &normals);
    let mut signed: Vec<f64> = (0..cloud.len())
        .filter(|&i| keep[i])
        .filter_map(|i| {
            let ray = normalize([cloud.x[i], cloud.y[i], cloud.z[i]]);
            let t = angle_deg(ray, truth[i]);
            ((40.0..70.0).contains(&t)).then(|| ri.incidence_deg[i] as f64 - t)
        })
        .filter(|e| e.is_finite())
        .collect();
    assert!(signed.len() > 100, "{} flank points", signed.len());
    percentile(&mut signed, 0.5)
}

/// On a slim column the variance alone lets the neighbourhood grow round
/// the surface, and the scan samples its near side more densely, so the
/// plane leans towards the scanner and the flanks' incidence reads low;
/// weighing the bend's bias keeps it near the truth.
#[test]
fn slim_columns_keep_their_flanks_incidence() {
    for (k, (dist, r)) in [(8.0f64, 0.3f64), (12.0, 0.5)].into_iter().enumerate() {
        let span = f64::asin(r / dist).to_degrees() * 1.05;
        let el = f64::atan(0.6 / dist).to_degrees();
        let (cloud, truth, interior) = scan(
            (-span, span),
            (-el, el),
            17 + k as u64,
            column(dist, r, 0.6),
        );
        let bent = flank_incidence_bias(&cloud, &truth, &interior, &NormalOptions::default());
        let unbent = NormalOptions {
            bend: false,
            ..Default::default()
        };
        let plain = flank_incidence_bias(&cloud, &truth, &interior, &unbent);
        eprintln!("column r {r} m at {dist} m, incidence 40–70°: median error {bent:+.2}° (the variance alone {plain:+.2}°)");
        assert!(bent.abs() <= 1.5, "bend weighed: {bent:+.2}°");
        assert!(
            plain.abs() >= 3.0 * bent.abs(),
            "the variance alone: {plain:+.2}°"
        );
    }
}
