//! The synthetic room the geometry and reflectance benches scan.

use albedo::{PointCloud, SensorOrigin};

/// Casts `n` rays from (0, 0, 1.5) into an axis-aligned room with a pillar.
pub fn room_scan(n: usize) -> PointCloud {
    let (lo, hi) = ([-8.0, -5.0, 0.0], [12.0, 7.0, 4.0]);
    let origin = [0.0, 0.0, 1.5];
    let rows = ((n as f64 / 2.0).sqrt()).round().max(1.0) as usize;
    let cols = n.div_ceil(rows);
    let mut c = PointCloud {
        x: Vec::with_capacity(n),
        y: Vec::with_capacity(n),
        z: Vec::with_capacity(n),
        origin: SensorOrigin::Single(origin),
        ..Default::default()
    };
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    let mut gauss = move || {
        let mut u = || {
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
        };
        let (a, b) = (u().max(1e-300), u());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    };
    'outer: for r in 0..rows {
        let el = -1.2 + 2.4 * (r as f64 + 0.5) / rows as f64;
        for k in 0..cols {
            if c.x.len() == n {
                break 'outer;
            }
            let az = std::f64::consts::TAU * (k as f64 + 0.5) / cols as f64;
            let d = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()];
            // Exit distance from inside the room box.
            let mut t = f64::INFINITY;
            for a in 0..3 {
                if d[a].abs() > 1e-12 {
                    let bound = if d[a] > 0.0 { hi[a] } else { lo[a] };
                    t = t.min((bound - origin[a]) / d[a]);
                }
            }
            // A 1 m square pillar centred at (4, 2).
            let (px, py, h) = (4.0, 2.0, 0.5);
            for (axis, sign) in [(0usize, -1.0), (0, 1.0), (1, -1.0), (1, 1.0)] {
                let plane = if axis == 0 {
                    px + sign * h
                } else {
                    py + sign * h
                };
                if d[axis].abs() > 1e-12 {
                    let s = (plane - origin[axis]) / d[axis];
                    let other = 1 - axis;
                    let q = origin[other] + s * d[other];
                    let centre = if other == 0 { px } else { py };
                    if s > 0.0 && s < t && (q - centre).abs() <= h {
                        t = s;
                    }
                }
            }
            let t = t + 0.004 * gauss();
            c.x.push(origin[0] + t * d[0]);
            c.y.push(origin[1] + t * d[1]);
            c.z.push(origin[2] + t * d[2]);
        }
    }
    c
}
