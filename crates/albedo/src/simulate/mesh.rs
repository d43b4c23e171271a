//! Triangle meshes with a bounding-volume hierarchy, for ray casts.

use super::shapes::Hit;
use nalgebra::{Point3, Vector3};

#[derive(Clone, Copy, Debug, PartialEq)]
struct Node {
    lo: [f64; 3],
    hi: [f64; 3],
    /// Leaf: first index into `order`; inner: index of the right child (the
    /// left child follows this node).
    start: u32,
    /// Triangles in a leaf; 0 for an inner node.
    count: u32,
}

/// A triangle mesh in its local frame. Both sides of a triangle reflect.
#[derive(Clone, Debug, PartialEq)]
pub struct TriMesh {
    vertices: Vec<Point3<f64>>,
    triangles: Vec<[u32; 3]>,
    order: Vec<u32>,
    nodes: Vec<Node>,
}

const LEAF: usize = 4;

impl TriMesh {
    /// Builds the mesh; triangles with an index past the vertices are an error.
    pub fn new(vertices: Vec<[f64; 3]>, triangles: Vec<[u32; 3]>) -> Result<TriMesh, String> {
        if let Some(t) = triangles
            .iter()
            .find(|t| t.iter().any(|&i| i as usize >= vertices.len()))
        {
            return Err(format!(
                "triangle {t:?} refers past the {} vertices",
                vertices.len()
            ));
        }
        if triangles.is_empty() {
            return Err("the mesh has no triangles".into());
        }
        let vertices: Vec<Point3<f64>> = vertices.into_iter().map(Point3::from).collect();
        let mut mesh = TriMesh {
            order: (0..triangles.len() as u32).collect(),
            vertices,
            triangles,
            nodes: Vec::new(),
        };
        let n = mesh.order.len();
        mesh.build(0, n);
        Ok(mesh)
    }

    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    fn bounds(&self, range: std::ops::Range<usize>) -> ([f64; 3], [f64; 3]) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for &t in &self.order[range] {
            for &v in &self.triangles[t as usize] {
                let p = self.vertices[v as usize];
                for a in 0..3 {
                    lo[a] = lo[a].min(p[a]);
                    hi[a] = hi[a].max(p[a]);
                }
            }
        }
        (lo, hi)
    }

    fn centroid(&self, t: u32) -> Point3<f64> {
        let [a, b, c] = self.triangles[t as usize];
        let (a, b, c) = (
            self.vertices[a as usize],
            self.vertices[b as usize],
            self.vertices[c as usize],
        );
        Point3::from((a.coords + b.coords + c.coords) / 3.0)
    }

    /// Median split on the longest axis of the centroids.
    fn build(&mut self, start: usize, end: usize) -> usize {
        let (lo, hi) = self.bounds(start..end);
        let index = self.nodes.len();
        self.nodes.push(Node {
            lo,
            hi,
            start: start as u32,
            count: (end - start) as u32,
        });
        if end - start <= LEAF {
            return index;
        }
        let mut clo = [f64::INFINITY; 3];
        let mut chi = [f64::NEG_INFINITY; 3];
        for &t in &self.order[start..end] {
            let c = self.centroid(t);
            for a in 0..3 {
                clo[a] = clo[a].min(c[a]);
                chi[a] = chi[a].max(c[a]);
            }
        }
        let axis = (0..3)
            .max_by(|&a, &b| (chi[a] - clo[a]).total_cmp(&(chi[b] - clo[b])))
            .unwrap_or(0);
        let mid = (start + end) / 2;
        let mut order = std::mem::take(&mut self.order);
        order[start..end].select_nth_unstable_by(mid - start, |&x, &y| {
            self.centroid(x)[axis].total_cmp(&self.centroid(y)[axis])
        });
        self.order = order;
        self.build(start, mid);
        let right = self.build(mid, end);
        self.nodes[index].start = right as u32;
        self.nodes[index].count = 0;
        index
    }

    /// The nearest hit of the ray (dir unit length) with EPS < t ≤ max_t.
    pub fn cast_local(&self, origin: &Point3<f64>, dir: &Vector3<f64>, max_t: f64) -> Option<Hit> {
        let inv = Vector3::new(1.0 / dir.x, 1.0 / dir.y, 1.0 / dir.z);
        let mut best: Option<Hit> = None;
        let mut limit = max_t;
        let mut stack = [0u32; 64];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let index = stack[top];
            let node = self.nodes[index as usize];
            if !slab(&node, origin, &inv, limit) {
                continue;
            }
            if node.count > 0 {
                for &t in &self.order[node.start as usize..(node.start + node.count) as usize] {
                    if let Some(h) = self.triangle(t, origin, dir, limit) {
                        limit = h.t;
                        best = Some(h);
                    }
                }
            } else if top + 2 <= stack.len() {
                // The left child follows its parent; the right one is `start`.
                stack[top] = node.start;
                stack[top + 1] = index + 1;
                top += 2;
            }
        }
        best
    }

    /// Möller–Trumbore.
    fn triangle(
        &self,
        t: u32,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        max_t: f64,
    ) -> Option<Hit> {
        let [a, b, c] = self.triangles[t as usize];
        let (a, b, c) = (
            self.vertices[a as usize],
            self.vertices[b as usize],
            self.vertices[c as usize],
        );
        let (e1, e2) = (b - a, c - a);
        let p = dir.cross(&e2);
        let det = e1.dot(&p);
        if det.abs() < 1e-14 {
            return None;
        }
        let s = origin - a;
        let u = s.dot(&p) / det;
        if !(0.0..=1.0).contains(&u) {
            return None;
        }
        let q = s.cross(&e1);
        let v = dir.dot(&q) / det;
        if v < 0.0 || u + v > 1.0 {
            return None;
        }
        let dist = e2.dot(&q) / det;
        if !(dist > 1e-9 && dist <= max_t) {
            return None;
        }
        let n = e1.cross(&e2).normalize();
        Some(Hit {
            t: dist,
            normal: if n.dot(dir) > 0.0 { -n } else { n },
        })
    }
}

fn slab(node: &Node, origin: &Point3<f64>, inv: &Vector3<f64>, max_t: f64) -> bool {
    let (mut t0, mut t1) = (0.0f64, max_t);
    for a in 0..3 {
        let (mut n, mut f) = (
            (node.lo[a] - origin[a]) * inv[a],
            (node.hi[a] - origin[a]) * inv[a],
        );
        if n > f {
            std::mem::swap(&mut n, &mut f);
        }
        // NaN (0 · ∞ on a slab edge) leaves the interval unchanged.
        if n > t0 {
            t0 = n;
        }
        if f < t1 {
            t1 = f;
        }
        if t0 > t1 {
            return false;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate::Shape;

    /// A unit cube as 12 triangles.
    fn cube() -> TriMesh {
        let v: Vec<[f64; 3]> = (0..8)
            .map(|i| {
                [
                    if i & 1 == 0 { -0.5 } else { 0.5 },
                    if i & 2 == 0 { -0.5 } else { 0.5 },
                    if i & 4 == 0 { -0.5 } else { 0.5 },
                ]
            })
            .collect();
        let quads = [
            [0, 1, 3, 2],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 3, 7, 6],
            [0, 2, 6, 4],
            [1, 3, 7, 5],
        ];
        let t = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        TriMesh::new(v, t).unwrap()
    }

    /// A UV sphere of many triangles.
    fn sphere(stacks: usize, slices: usize) -> TriMesh {
        let mut v = Vec::new();
        for i in 0..=stacks {
            let th = std::f64::consts::PI * i as f64 / stacks as f64;
            for j in 0..slices {
                let ph = std::f64::consts::TAU * j as f64 / slices as f64;
                v.push([th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()]);
            }
        }
        let mut t = Vec::new();
        for i in 0..stacks {
            for j in 0..slices {
                let (a, b) = (
                    (i * slices + j) as u32,
                    (i * slices + (j + 1) % slices) as u32,
                );
                let (c, d) = (a + slices as u32, b + slices as u32);
                t.push([a, b, d]);
                t.push([a, d, c]);
            }
        }
        TriMesh::new(v, t).unwrap()
    }

    #[test]
    fn a_cube_mesh_casts_like_a_cuboid() {
        let mesh = cube();
        let cuboid = Shape::Cuboid {
            half_extents: [0.5; 3],
        };
        let mut state = 9u64;
        let mut u = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for _ in 0..2000 {
            let o = Point3::new(3.0 * u(), 3.0 * u(), 3.0);
            let d = (Point3::new(u(), u(), u()) - o).normalize();
            let a = mesh.cast_local(&o, &d, 100.0);
            let b = cuboid.cast_local(&o, &d, 100.0);
            assert_eq!(a.is_some(), b.is_some());
            if let (Some(a), Some(b)) = (a, b) {
                assert!((a.t - b.t).abs() < 1e-9 && (a.normal - b.normal).norm() < 1e-9);
            }
        }
    }

    #[test]
    fn the_bvh_finds_the_nearest_of_many_triangles() {
        let mesh = sphere(40, 60);
        assert_eq!(mesh.triangle_count(), 4800);
        let o = Point3::new(0.0, 0.0, 5.0);
        for k in 0..200 {
            let a = k as f64 * 0.1;
            let d = (Point3::new(0.3 * a.cos(), 0.3 * a.sin(), 0.0) - o).normalize();
            let hit = mesh.cast_local(&o, &d, 100.0).expect("hit");
            // Brute force over every triangle.
            let brute = (0..mesh.triangle_count() as u32)
                .filter_map(|t| mesh.triangle(t, &o, &d, 100.0))
                .map(|h| h.t)
                .fold(f64::INFINITY, f64::min);
            assert!((hit.t - brute).abs() < 1e-12);
            // Close to the analytic sphere (the tessellation is inside it).
            let p = o + d * hit.t;
            assert!((p.coords.norm() - 1.0).abs() < 5e-3);
        }
    }

    #[test]
    fn bad_indices_are_an_error() {
        assert!(TriMesh::new(vec![[0.0; 3]; 3], vec![[0, 1, 3]]).is_err());
    }
}
