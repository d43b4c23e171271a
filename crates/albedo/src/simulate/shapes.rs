//! Ray casts against primitives, in the primitive's local frame (as parry
//! does): the caller moves the ray into the frame and the hit back out.

use nalgebra::{Isometry3, Point3, Vector3};

/// A hit: distance along the (unit) ray and the outward unit normal, both in
/// the frame the ray was given in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub t: f64,
    pub normal: Vector3<f64>,
}

/// A primitive in its local frame.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// The plane z = 0 with normal +z; bounded to |x| ≤ half_x, |y| ≤ half_y
    /// when given. Both sides reflect (the normal returned faces the ray).
    Plane {
        half_extents: Option<[f64; 2]>,
    },
    /// An axis-aligned box centred at the origin.
    Cuboid {
        half_extents: [f64; 3],
    },
    Sphere {
        radius: f64,
    },
    /// A capped cylinder along z, centred at the origin.
    Cylinder {
        radius: f64,
        half_height: f64,
    },
    /// A triangle mesh with its BVH.
    Mesh(std::sync::Arc<super::mesh::TriMesh>),
}

/// Hits closer than this are ignored (a ray leaving a surface).
const EPS: f64 = 1e-9;

impl Shape {
    /// The nearest hit of the ray `origin + t·dir` (dir unit length), for
    /// EPS < t ≤ max_t, in the local frame.
    pub fn cast_local(&self, origin: &Point3<f64>, dir: &Vector3<f64>, max_t: f64) -> Option<Hit> {
        match self {
            Shape::Mesh(mesh) => mesh.cast_local(origin, dir, max_t),
            Shape::Plane { half_extents } => cast_plane(half_extents, origin, dir, max_t),
            Shape::Sphere { radius } => cast_sphere(*radius, origin, dir, max_t),
            Shape::Cuboid { half_extents } => cast_cuboid(half_extents, origin, dir, max_t),
            Shape::Cylinder {
                radius,
                half_height,
            } => cast_cylinder((*radius, *half_height), origin, dir, max_t),
        }
    }

    /// The nearest hit of a world-frame ray against the shape placed at `pose`.
    pub fn cast(
        &self,
        pose: &Isometry3<f64>,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        max_t: f64,
    ) -> Option<Hit> {
        let local_origin = pose.inverse_transform_point(origin);
        let local_dir = pose.inverse_transform_vector(dir);
        self.cast_local(&local_origin, &local_dir, max_t)
            .map(|h| Hit {
                t: h.t,
                normal: pose.transform_vector(&h.normal),
            })
    }
}

/// The plane z = 0 (within ±half_extents when bounded); its normal faces the ray.
fn cast_plane(
    half_extents: &Option<[f64; 2]>,
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
    max_t: f64,
) -> Option<Hit> {
    if dir.z.abs() < 1e-15 {
        return None;
    }
    let t = -origin.z / dir.z;
    if !(t > EPS && t <= max_t) {
        return None;
    }
    let p = origin + dir * t;
    if let Some([hx, hy]) = half_extents {
        if p.x.abs() > *hx || p.y.abs() > *hy {
            return None;
        }
    }
    let n = if dir.z < 0.0 {
        Vector3::z()
    } else {
        -Vector3::z()
    };
    Some(Hit { t, normal: n })
}

/// A sphere about the origin; from inside, the surface faces the ray's origin.
fn cast_sphere(radius: f64, origin: &Point3<f64>, dir: &Vector3<f64>, max_t: f64) -> Option<Hit> {
    let o = origin.coords;
    let b = o.dot(dir);
    let c = o.norm_squared() - radius * radius;
    let disc = b * b - c;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    let t = if -b - s > EPS { -b - s } else { -b + s };
    (t > EPS && t <= max_t).then(|| {
        let n = (o + dir * t) / radius;
        // From inside, the surface faces the ray's origin.
        Hit {
            t,
            normal: if c < 0.0 { -n } else { n },
        }
    })
}

/// An axis-aligned box about the origin, by the slab method.
fn cast_cuboid(
    half_extents: &[f64; 3],
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
    max_t: f64,
) -> Option<Hit> {
    // Slab method.
    let (mut t_near, mut t_far) = (f64::NEG_INFINITY, f64::INFINITY);
    let mut axis_near = 0;
    let mut axis_far = 0;
    for a in 0..3 {
        let (o, d, h) = (origin[a], dir[a], half_extents[a]);
        if d.abs() < 1e-15 {
            if o.abs() > h {
                return None;
            }
            continue;
        }
        let (mut t0, mut t1) = ((-h - o) / d, (h - o) / d);
        if t0 > t1 {
            std::mem::swap(&mut t0, &mut t1);
        }
        if t0 > t_near {
            t_near = t0;
            axis_near = a;
        }
        if t1 < t_far {
            t_far = t1;
            axis_far = a;
        }
    }
    if t_near > t_far {
        return None;
    }
    let (t, axis, sign) = if t_near > EPS {
        (t_near, axis_near, -dir[axis_near].signum())
    } else {
        // Inside: the exit face, facing back at the ray.
        (t_far, axis_far, -dir[axis_far].signum())
    };
    if !(t > EPS && t <= max_t) {
        return None;
    }
    let mut n = Vector3::zeros();
    n[axis] = sign;
    Some(Hit { t, normal: n })
}

/// A capped cylinder about the z axis: the nearer of the side and the caps.
fn cast_cylinder(
    (radius, half_height): (f64, f64),
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
    max_t: f64,
) -> Option<Hit> {
    let mut best: Option<Hit> = None;
    let mut keep = |t: f64, n: Vector3<f64>| {
        if t > EPS && t <= max_t && best.is_none_or(|b| t < b.t) {
            best = Some(Hit { t, normal: n });
        }
    };
    // Side: x² + y² = r².
    let (a, b, c) = (
        dir.x * dir.x + dir.y * dir.y,
        origin.x * dir.x + origin.y * dir.y,
        origin.x * origin.x + origin.y * origin.y - radius * radius,
    );
    if a > 1e-15 {
        let disc = b * b - a * c;
        if disc >= 0.0 {
            for t in [(-b - disc.sqrt()) / a, (-b + disc.sqrt()) / a] {
                let p = origin + dir * t;
                if p.z.abs() <= half_height {
                    let n = Vector3::new(p.x, p.y, 0.0) / radius;
                    keep(t, if n.dot(dir) > 0.0 { -n } else { n });
                }
            }
        }
    }
    // Caps: z = ±h.
    if dir.z.abs() > 1e-15 {
        for z in [-half_height, half_height] {
            let t = (z - origin.z) / dir.z;
            let p = origin + dir * t;
            if p.x * p.x + p.y * p.y <= radius * radius {
                let n = Vector3::new(0.0, 0.0, -dir.z.signum());
                keep(t, n);
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};
    use proptest::prelude::*;

    #[test]
    fn ray_hits_a_tilted_plane_where_the_geometry_says() {
        // A plane through (5, 0, 0) whose normal is tilted 30° from -x about z.
        let tilt = 30f64.to_radians();
        let normal = Vector3::new(-tilt.cos(), tilt.sin(), 0.0);
        let rot = UnitQuaternion::rotation_between(&Vector3::z(), &normal).unwrap();
        let pose = Isometry3::from_parts(Translation3::new(5.0, 0.0, 0.0), rot);
        let plane = Shape::Plane { half_extents: None };
        let dir = Vector3::new(1.0, 0.2, -0.1).normalize();
        let hit = plane.cast(&pose, &Point3::origin(), &dir, 100.0).unwrap();
        // Analytic: t = (c · n) / (d · n).
        let t = Vector3::new(5.0, 0.0, 0.0).dot(&normal) / dir.dot(&normal);
        assert!((hit.t - t).abs() < 1e-12, "{} vs {}", hit.t, t);
        assert!((hit.normal - normal).norm() < 1e-12);
    }

    fn shapes() -> Vec<Shape> {
        vec![
            Shape::Sphere { radius: 1.3 },
            Shape::Cuboid {
                half_extents: [0.5, 1.0, 2.0],
            },
            Shape::Cylinder {
                radius: 0.8,
                half_height: 1.2,
            },
        ]
    }

    /// Is a local point inside the closed shape?
    fn inside(s: &Shape, p: &Point3<f64>) -> bool {
        match s {
            Shape::Sphere { radius } => p.coords.norm() < *radius,
            Shape::Cuboid { half_extents: h } => (0..3).all(|a| p[a].abs() < h[a]),
            Shape::Cylinder {
                radius,
                half_height,
            } => p.x * p.x + p.y * p.y < radius * radius && p.z.abs() < *half_height,
            Shape::Plane { .. } | Shape::Mesh(_) => false,
        }
    }

    proptest! {
        /// Seeded random rays from outside: a point nudged along the normal is
        /// outside the shape, one nudged against it is inside, and the normal
        /// faces the ray.
        #[test]
        fn hits_lie_on_the_surface(which in 0usize..3, theta in 0.0f64..std::f64::consts::PI, phi in 0.0f64..std::f64::consts::TAU, aim in proptest::collection::vec(-0.5f64..0.5, 3)) {
            let s = &shapes()[which];
            let origin = Point3::new(6.0 * theta.sin() * phi.cos(), 6.0 * theta.sin() * phi.sin(), 6.0 * theta.cos());
            let target = Point3::new(aim[0], aim[1], aim[2]);
            let dir = (target - origin).normalize();
            let hit = s.cast_local(&origin, &dir, 100.0);
            prop_assert!(hit.is_some(), "a ray at the centre region must hit");
            let hit = hit.unwrap();
            let p = origin + dir * hit.t;
            prop_assert!(!inside(s, &(p + hit.normal * 1e-6)));
            prop_assert!(inside(s, &(p - hit.normal * 1e-6)));
            prop_assert!(hit.normal.dot(&dir) < 0.0);
            prop_assert!((hit.normal.norm() - 1.0).abs() < 1e-12);
        }
    }
}
