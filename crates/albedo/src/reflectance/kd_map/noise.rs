//! The bilateral noise scale, and what the k_d map's passes work on.

use super::*;

/// Without signatures the bilateral scale is the median spread of the
/// points whose index in the cloud is a multiple of this (about 50k
/// points): chosen by index, so that a tiled run picks the same points.
pub fn noise_stride(points: usize) -> usize {
    (points / 50_000).max(1)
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
        let samples = samples_of(&index, &returns, options, &default_table);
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
