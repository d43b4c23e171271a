//! Selection of the k nearest among a block's candidates, and the small
//! geometric helpers the block search shares.

use super::Candidates;

#[inline]
pub(super) fn dist2(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
}

/// (squared distance, id) packed in one u64 that orders like the pair: a
/// non-negative f32's bits order like its value, so selection compares
/// plain integers.
#[inline]
pub(super) fn pack(d2: f32, id: u32) -> u64 {
    ((d2.to_bits() as u64) << 32) | id as u64
}

#[inline]
pub(super) fn packed_distance(key: u64) -> f32 {
    f32::from_bits((key >> 32) as u32)
}

/// The k smallest (squared distance, id) of the candidates, packed (see
/// [`pack`]), ascending (or, with `sorted` false, in no particular order).
/// `hint` is a guess of the k-th squared distance (the previous point's, in
/// curve order): one pass keeps the few candidates below 1.5 × the guess;
/// those below 0.8 × the guess (usually a few fewer than k) are surely in,
/// so only the missing handful is picked from the rest, by repeated minimum.
/// (A general selection of the k among them took a tenth of all normals'
/// time.)
pub(super) fn nearest_k(
    p: &[f32; 3],
    cand: &Candidates,
    k: usize,
    sorted: bool,
    hint: f32,
    top: &mut Vec<u64>,
    dist: &mut Vec<f32>,
) {
    let ids = &cand.ids;
    let m = ids.len();
    let limit = if hint > 0.0 {
        hint * 1.5
    } else {
        f32::INFINITY
    };
    // The distances in one loop that the compiler vectorizes, then a
    // branch-free compaction: every candidate's key is written, and the
    // slot advances only for those within the limit.
    dist.clear();
    dist.extend(cand.x.iter().zip(&cand.y).zip(&cand.z).map(|((x, y), z)| {
        let (x, y, z) = (x - p[0], y - p[1], z - p[2]);
        x * x + y * y + z * z
    }));
    top.clear();
    top.resize(m, 0);
    let mut len = 0;
    for (&dq, &id) in dist.iter().zip(ids) {
        top[len] = pack(dq, id);
        len += usize::from(dq <= limit);
    }
    top.truncate(len);
    if len < k {
        // The guess was too small: every candidate.
        top.clear();
        top.extend(dist.iter().zip(ids).map(|(&dq, &id)| pack(dq, id)));
    } else if len > k && hint > 0.0 {
        // The sure ones to the front (branch-free partition)…
        let sure = pack(hint * 0.8, u32::MAX);
        let mut a = 0;
        for t in 0..len {
            let key = top[t];
            top.swap(t, a);
            a += usize::from(key <= sure);
        }
        if a < k && k - a <= 8 {
            // …then the nearest of the others, one by one.
            for t in a..k {
                let (mut best, mut at) = (top[t], t);
                for (u, &key) in top.iter().enumerate().skip(t + 1) {
                    let less = key < best;
                    best = if less { key } else { best };
                    at = if less { u } else { at };
                }
                top.swap(t, at);
            }
            top.truncate(k);
        } else if a < k {
            top[a..].select_nth_unstable(k - a - 1);
            top.truncate(k);
        }
    }
    if top.len() > k {
        top.select_nth_unstable(k - 1);
        top.truncate(k);
    }
    if sorted {
        top.sort_unstable();
    }
}

/// Centre of the bounding box of `pts` and the radius about it that holds them.
pub(super) fn ball(pts: &[[f32; 3]]) -> ([f32; 3], f32) {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in pts {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let c = [
        (lo[0] + hi[0]) / 2.0,
        (lo[1] + hi[1]) / 2.0,
        (lo[2] + hi[2]) / 2.0,
    ];
    let rho = pts
        .iter()
        .map(|p| dist2(p, &c))
        .fold(0.0f32, f32::max)
        .sqrt();
    (c, rho)
}
