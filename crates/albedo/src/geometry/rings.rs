//! The beam (ring) of each point of a spinning-LiDAR frame stored without a
//! ring field, as KITTI's `.bin` files are: the points come beam by beam,
//! each beam one revolution in azimuth, so a new beam starts each time the
//! azimuth has turned once more.

use crate::PointCloud;

/// Ring ids from the point order: a new ring starts each time the azimuth,
/// followed along the order, has completed another turn. None for an empty
/// cloud or one with no full turn.
pub fn rings_from_order(cloud: &PointCloud) -> Option<Vec<u32>> {
    let n = cloud.len();
    let az: Vec<f64> = (0..n).map(|i| cloud.y[i].atan2(cloud.x[i])).collect();
    // The rotation's sense: the sign of most small steps.
    let (mut up, mut down) = (0usize, 0usize);
    for w in az.windows(2) {
        let d = w[1] - w[0];
        if d.abs() < 0.1 {
            if d > 0.0 {
                up += 1;
            } else if d < 0.0 {
                down += 1;
            }
        }
    }
    if up + down == 0 {
        return None;
    }
    let sense = if up >= down { 1.0 } else { -1.0 };
    // Unwrap the azimuth along the point order: it advances by a full turn
    // per ring, and a ring ends one turn after it began (KITTI's begin at
    // the front, so the ±180° seam falls mid-ring and is no boundary).
    let mut small: Vec<f64> = az
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .filter(|d| *d < 0.1 && *d > 0.0)
        .collect();
    let step = if small.is_empty() {
        0.0
    } else {
        let mid = small.len() / 2;
        *small.select_nth_unstable_by(mid, f64::total_cmp).1
    };
    let mut out = Vec::with_capacity(n);
    let (mut unwrapped, mut prev, mut ring_start) = (0.0f64, f64::NAN, 0.0f64);
    let mut ring = 0u32;
    for &a in &az {
        if a.is_finite() {
            if prev.is_finite() {
                let mut d = a - prev;
                if d > std::f64::consts::PI {
                    d -= std::f64::consts::TAU;
                } else if d < -std::f64::consts::PI {
                    d += std::f64::consts::TAU;
                }
                unwrapped += sense * d;
                // Another turn completed (within half a step): a new ring,
                // anchored at its own first return so errors do not add up.
                if unwrapped - ring_start >= std::f64::consts::TAU - 0.5 * step {
                    ring += 1;
                    ring_start = unwrapped;
                }
            } else {
                ring_start = unwrapped;
            }
            prev = a;
        }
        out.push(ring);
    }
    // A last ring of a few returns is the previous one's tail, a hair over a turn.
    let last = out.iter().rev().take_while(|&&r| r == ring).count();
    if ring > 0 && last < n / (4 * (ring as usize + 1)) {
        for r in out.iter_mut().rev().take(last) {
            *r = ring - 1;
        }
        ring -= 1;
    }
    (ring > 0).then_some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_turns_make_three_rings() {
        let mut c = PointCloud::default();
        for ring in 0..3 {
            for k in 0..360 {
                // Clockwise as KITTI's HDL-64E: azimuth decreasing.
                let a = std::f64::consts::PI - (k as f64 + 0.5).to_radians();
                c.x.push(10.0 * a.cos());
                c.y.push(10.0 * a.sin());
                c.z.push(ring as f64);
            }
        }
        let r = rings_from_order(&c).unwrap();
        assert_eq!(r[0], 0);
        assert_eq!(r[359], 0);
        assert_eq!(r[360], 1);
        assert_eq!(r[1079], 2);
    }
}
