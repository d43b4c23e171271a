//! The bilateral noise scale, and what the k_d map's passes work on.

use super::*;

/// Without signatures the bilateral scale is the median spread of about
/// one point in this many (about 50k points), see [`in_noise_sample`].
pub fn noise_stride(points: usize) -> usize {
    (points / 50_000).max(1)
}

/// Whether the point at (x, y, z) is in the noise sample of a cloud whose
/// stride is `stride`: chosen by a hash of its coordinates (on a 0.1 mm
/// grid), not by its place in the file, so that a tiled run, or a survey
/// cut into files in any order, samples the same points.
pub fn in_noise_sample(x: f64, y: f64, z: f64, stride: usize) -> bool {
    if stride <= 1 {
        return true;
    }
    let q = |v: f64| (v * 1e4).round() as i64 as u64;
    // SplitMix64's finaliser over the three grid coordinates.
    let mut h = q(x)
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(q(y).rotate_left(21))
        .wrapping_add(q(z).rotate_left(42));
    h = (h ^ (h >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h = (h ^ (h >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    h ^= h >> 31;
    h.is_multiple_of(stride as u64)
}

/// What both passes work on: the points' flags, the index over the mapped
/// ones, the curves' tables and the per-point samples.
pub(super) struct Prepared {
    pub(super) flags: Vec<u8>,
    pub(super) index: KnnIndex,
    pub(super) default_table: Table,
    pub(super) sig_tables: Vec<Table>,
    pub(super) samples: Samples,
}

impl Prepared {
    pub(super) fn new(
        cloud: &PointCloud,
        (range, incidence_deg): (&[f32], &[f32]),
        intensity: &[f32],
        attenuation: &Attenuation,
        options: &KdOptions,
    ) -> Prepared {
        let flags = point_flags(cloud, range, incidence_deg, intensity, options);
        let index = KnnIndex::build_about(cloud, |i| flags[i] == 2, options.frame.as_ref());
        let default_table = match &options.angle_response {
            Some((deg, factor)) => Table::from_fn(|theta| {
                (
                    crate::reflectance::attenuation::interpolate(deg, factor, theta.to_degrees()),
                    options.basis.terms(theta).1,
                )
            }),
            None => Table::new(&options.basis),
        };
        let sig_tables: Vec<Table> = options
            .signatures
            .iter()
            .map(|s| Table::new(&s.basis))
            .collect();
        let returns = Returns {
            range,
            incidence_deg,
            intensity,
            attenuation,
        };
        let planarity = cloud
            .field(crate::cloud::names::PLANARITY)
            .map(|f| &f.data)
            .filter(|d| d.len() == cloud.len());
        let samples = samples_of(&index, &returns, options, &default_table, planarity);
        Prepared {
            flags,
            index,
            default_table,
            sig_tables,
            samples,
        }
    }
}

/// The spreads of single-point k_d around the mapped points `sampled` picks
/// (by cloud index) without signatures: what a tiled run gathers from each
/// tile, the median of all of which is the bilateral scale of the whole.
pub fn noise_spreads(
    cloud: &PointCloud,
    (range, incidence_deg): (&[f32], &[f32]),
    attenuation: &Attenuation,
    options: &KdOptions,
    sampled: &(dyn Fn(usize) -> bool + Sync),
) -> Vec<f32> {
    let Some(intensity) = &cloud.intensity else {
        return Vec::new();
    };
    let p = Prepared::new(
        cloud,
        (range, incidence_deg),
        &intensity.values,
        attenuation,
        options,
    );
    let pass = Pass {
        index: &p.index,
        samples: &p.samples,
        options,
        tables: &p.sig_tables,
        default_table: &p.default_table,
        k: options.k.max(3),
        pass1: Vec::new(),
        noise: 0.0,
        all_assigned: super::all_assigned(options, cloud.len()),
        normals: None,
    };
    pass.first_pass(&[], sampled)
        .into_iter()
        .map(|(v, _)| v)
        .collect()
}

/// The bilateral scale from spreads (NaN ones left out).
pub fn noise_of(spreads: &mut Vec<f32>) -> f64 {
    spreads.retain(|v| v.is_finite());
    (median(spreads) as f64).max(1e-3)
}
