//! Self-calibration on the shared real scans, against what each dataset
//! offers as a reference: Ouster's on-sensor `reflectivity`, SemanticKITTI's
//! labels, the airborne LAS ground class.

mod common;

use albedo::eval::roc;
use albedo::reflectance::selfcal::{calibrate_scan, spearman, SelfCalOptions, SelfCalibration};
use albedo::PointCloud;

struct Calibrated {
    cloud: PointCloud,
    cal: SelfCalibration,
    /// Per-point k_d = I / (Z g gain).
    kd: Vec<f64>,
    raw: Vec<f64>,
    range: Vec<f32>,
    incidence: Vec<f32>,
}

fn run(path: &std::path::Path, ring: Option<Vec<u32>>, options: &SelfCalOptions) -> Calibrated {
    let read = albedo::io::read(path, &albedo::io::ReadOptions::default()).unwrap();
    let cloud = read.cloud;
    let (cal, g) = calibrate_scan(&cloud, ring.as_deref(), options).expect("self-calibration");
    let intensity = cloud.intensity.as_ref().unwrap();
    let att = cal.attenuation();
    let kd: Vec<f64> = (0..cloud.len())
        .map(|i| {
            let gain = ring
                .as_ref()
                .and_then(|r| cal.ring_gain.get(r[i] as usize))
                .copied()
                .unwrap_or(1.0);
            intensity.values[i] as f64
                / (att.evaluate(g.range[i] as f64)
                    * cal.angle_response(g.incidence_deg[i] as f64)
                    * gain)
        })
        .collect();
    let raw = intensity.values.iter().map(|v| *v as f64).collect();
    Calibrated {
        cloud,
        cal,
        kd,
        raw,
        range: g.range,
        incidence: g.incidence_deg,
    }
}

fn report(name: &str, c: &SelfCalibration) {
    eprintln!(
        "{name}: {} patches, {} points, residual σ {:.3} (log)",
        c.patches, c.points_used, c.residual_sigma
    );
    eprintln!(
        "  Z: {}",
        c.range
            .iter()
            .zip(&c.range_factor)
            .map(|(r, z)| format!("{r:.1}m:{z:.3}"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    eprintln!(
        "  g: {}",
        c.angle_deg
            .iter()
            .zip(&c.angle_factor)
            .map(|(a, g)| format!("{a:.0}°:{g:.3}"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    if !c.ring_gain.is_empty() {
        let lo = c.ring_gain.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = c.ring_gain.iter().copied().fold(0.0, f64::max);
        eprintln!("  ring gains {} rings, {lo:.3}..{hi:.3}", c.ring_gain.len());
    }
    eprintln!(
        "  not pinned down: ranges {:?}, angles {:?}",
        c.unpinned_ranges, c.unpinned_angles
    );
}

fn field(cloud: &PointCloud, name: &str) -> Vec<f64> {
    cloud.field(name).unwrap().data.to_f64_vec()
}

/// Spearman correlations with Ouster's on-sensor `reflectivity`: (k_d,
/// signal / Z(r), raw signal), over the points with a reflectivity.
fn ouster_spearman(file: &str, per_ring: bool) -> Option<(f64, f64, f64)> {
    let path = common::shared_file(file)?;
    let read = albedo::io::read(&path, &albedo::io::ReadOptions::default()).unwrap();
    let ring: Vec<u32> = field(&read.cloud, "ring")
        .iter()
        .map(|v| *v as u32)
        .collect();
    let options = SelfCalOptions {
        per_ring,
        ..Default::default()
    };
    let c = run(&path, Some(ring.clone()), &options);
    report(file, &c.cal);
    let refl = field(&c.cloud, "reflectivity");
    let valid: Vec<usize> = (0..c.cloud.len())
        .filter(|&i| c.kd[i].is_finite() && refl[i] > 0.0)
        .collect();
    let pick = |v: &[f64]| valid.iter().map(|&i| v[i]).collect::<Vec<f64>>();
    let (kd, raw, rf) = (pick(&c.kd), pick(&c.raw), pick(&refl));
    let att = c.cal.attenuation();
    let range_only: Vec<f64> = valid
        .iter()
        .map(|&i| {
            let gain = c
                .cal
                .ring_gain
                .get(ring[i] as usize)
                .copied()
                .unwrap_or(1.0);
            c.raw[i] / att.evaluate(c.range[i] as f64) / gain
        })
        .collect();
    let s = (
        spearman(&kd, &rf),
        spearman(&range_only, &rf),
        spearman(&raw, &rf),
    );
    eprintln!(
        "{file} (ring gains {per_ring}): Spearman with reflectivity: k_d {:.4}, signal / Z(r) {:.4}, raw signal {:.4} ({} points)",
        s.0,
        s.1,
        s.2,
        kd.len()
    );
    Some(s)
}

/// Issue 7's target: k_d from signal, range and angle alone ranks like the
/// firmware's reflectivity with Spearman ≥ 0.95, above raw signal's. The
/// reflectivity corrects range (and beam) only, so signal / Z(r) is the
/// like-for-like figure; k_d also removes g(θ) and must stay close.
#[test]
fn ouster_os2_kd_ranks_like_the_sensors_reflectivity() {
    for per_ring in [false, true] {
        let Some((kd, range_only, raw)) = ouster_spearman(common::OUSTER_128, per_ring) else {
            return;
        };
        assert!(kd >= 0.95 && kd > raw, "k_d {kd}, raw {raw}");
        assert!(range_only >= kd, "range only {range_only}, k_d {kd}");
    }
}

/// The OS1-32's raw signal ranks poorly (its beams differ by ±15 % in the
/// firmware's own calibration): the ring gains must recover most of it.
#[test]
fn ouster_os1_ring_gains_recover_the_beams_calibration() {
    let Some((without, _, raw)) = ouster_spearman(common::OUSTER_32, false) else {
        return;
    };
    let (with, _, _) = ouster_spearman(common::OUSTER_32, true).unwrap();
    assert!(
        raw < 0.7 && without > raw + 0.15,
        "raw {raw}, k_d {without}"
    );
    assert!(
        with > without + 0.03 && with > 0.9,
        "with gains {with}, without {without}"
    );
}

fn cv(v: &[f64]) -> f64 {
    let v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64;
    var.sqrt() / m
}

#[test]
fn semantickitti_kd_separates_classes_better_than_raw_intensity() {
    let Some(path) = common::shared_file(common::KITTI_0) else {
        return;
    };
    let read = albedo::io::read(&path, &albedo::io::ReadOptions::default()).unwrap();
    let ring = albedo::geometry::rings::rings_from_order(&read.cloud).unwrap();
    let rings = ring.iter().max().unwrap() + 1;
    let mut sizes = vec![0usize; rings as usize];
    for &r in &ring {
        sizes[r as usize] += 1;
    }
    eprintln!("kitti 000000: {rings} rings recovered from the point order, sizes {sizes:?}");
    assert_eq!(rings, 64);
    let c = run(&path, Some(ring), &SelfCalOptions::default());
    report("kitti 000000", &c.cal);
    let label = field(&c.cloud, "label");
    let class = |id: f64| -> Vec<usize> { (0..label.len()).filter(|&i| label[i] == id).collect() };
    let mut worse = Vec::new();
    for (name, id) in [
        ("road", 40.0),
        ("sidewalk", 48.0),
        ("building", 50.0),
        ("vegetation", 70.0),
        ("terrain", 72.0),
    ] {
        let idx = class(id);
        let kd: Vec<f64> = idx.iter().map(|&i| c.kd[i]).collect();
        let raw: Vec<f64> = idx.iter().map(|&i| c.raw[i]).collect();
        let (a, b) = (cv(&kd), cv(&raw));
        eprintln!("  CV {name:<10} k_d {a:.3}  raw {b:.3}");
        if a > b {
            worse.push(name);
        }
    }
    /// (name, positive classes, negative classes or None for the rest)
    type Task<'a> = (&'a str, Vec<f64>, Option<Vec<f64>>);
    let tasks: [Task; 5] = [
        ("lane-marking vs road", vec![60.0], Some(vec![40.0])),
        ("road vs sidewalk", vec![40.0], Some(vec![48.0])),
        ("vegetation vs terrain", vec![70.0], Some(vec![72.0])),
        ("car vs rest", vec![10.0], None),
        ("traffic-sign vs rest", vec![81.0], None),
    ];
    for (name, pos, neg) in tasks {
        let classes: Vec<Option<bool>> = label
            .iter()
            .map(|&l| {
                if pos.contains(&l) {
                    Some(true)
                } else if neg.as_ref().is_none_or(|n| n.contains(&l)) {
                    Some(false)
                } else {
                    None
                }
            })
            .collect();
        let a = roc(&c.kd, &classes).map_or(f64::NAN, |r| r.auc);
        let b = roc(&c.raw, &classes).map_or(f64::NAN, |r| r.auc);
        eprintln!("  AUC {name:<22} k_d {a:.3}  raw {b:.3}");
    }
    let _ = c.incidence;
    // Issue 7's CV target: lower for most classes, higher for none.
    assert!(worse.is_empty(), "CV worse for {worse:?}");
}

fn banding(cloud: &PointCloud, value: &[f64], range: &[f32]) -> f64 {
    let grid = cloud.grid.as_ref().expect("organized");
    albedo::eval::stripe_contrast(grid, value, range, 0.03).expect("adjacent beams")
}

/// Issue 7: per-beam gains on the frames whose intensity is raw and that
/// carry a ring field. The ring gains must lessen the stripes between
/// adjacent beams that k_d without them leaves.
#[test]
fn ring_gains_lessen_the_stripes_between_beams() {
    for file in [common::PCD_128, common::OUSTER_32, common::OUSTER_128] {
        let Some(path) = common::shared_file(file) else {
            return;
        };
        let read = albedo::io::read(&path, &albedo::io::ReadOptions::default()).unwrap();
        let ring: Vec<u32> = field(&read.cloud, "ring")
            .iter()
            .map(|v| *v as u32)
            .collect();
        let without = run(&path, Some(ring.clone()), &SelfCalOptions::default());
        let options = SelfCalOptions {
            per_ring: true,
            ..Default::default()
        };
        let with = run(&path, Some(ring), &options);
        let mut gains = with.cal.ring_gain.clone();
        gains.sort_by(f64::total_cmp);
        let q = |p: f64| gains[((gains.len() - 1) as f64 * p).round() as usize];
        let (b_raw, b_without, b_with) = (
            banding(&with.cloud, &with.raw, &with.range),
            banding(&with.cloud, &without.kd, &with.range),
            banding(&with.cloud, &with.kd, &with.range),
        );
        eprintln!(
            "{file}: {} ring gains, 5–95 % {:.3}–{:.3}; stripes (median |Δ ln| between adjacent beams): raw {b_raw:.4}, k_d {b_without:.4}, k_d with ring gains {b_with:.4}; residual σ {:.3} -> {:.3}",
            gains.len(),
            q(0.05),
            q(0.95),
            without.cal.residual_sigma,
            with.cal.residual_sigma
        );
        assert!(b_with < b_without, "{file}: {b_with} against {b_without}");
    }
}
