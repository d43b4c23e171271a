//! The neighbour graphs region growing walks: the k nearest of every
//! point, or an organized scan's row × column grid. Rows are positions in
//! an order of the graph's own (Hilbert order for the k nearest, the
//! cloud's order for a grid or a graph assembled tile by tile out of core).

use super::NO_SEGMENT;
use crate::geometry::neighbours::KnnIndex;
use crate::PointCloud;
use rayon::prelude::*;

/// The k-nearest graph over the valid points in Hilbert order, and that
/// order (position → cloud index).
pub(crate) fn knn_graph(cloud: &PointCloud, k: usize) -> (Graph, Vec<u32>) {
    let index = KnnIndex::build(cloud, |i| cloud.is_valid(i));
    crate::timing::mark("graph inputs");
    let graph = Graph::Table(Table::new(&index, k));
    // The tree and the local coordinates (~30 bytes a point) are done with:
    // their memory goes to the growing's arrays instead of adding to them.
    (graph, index.sorted)
}

/// Grid neighbours farther apart than this fraction of the point's range
/// are not joined: a depth jump (an edge in front of a wall) or the seam of
/// a scan that does not close its circle. A scanner's angular step is far
/// below 5 % (3°).
pub const GRID_GAP: f64 = 0.05;

/// The eight grid neighbours, edge neighbours first.
const GRID_STEPS: [(i64, i64); 8] = [
    (0, -1),
    (0, 1),
    (-1, 0),
    (1, 0),
    (-1, -1),
    (-1, 1),
    (1, -1),
    (1, 1),
];

/// The grid graph over every point of the cloud in its order (no
/// neighbour for a point that is not a measurement; columns wrap, as a
/// full turn of a terrestrial scanner does; the gap test cuts the seam
/// where it does not close). A dense grid in row-major order (point i at
/// row i / cols, column i % cols: a full scan as it is read) keeps only
/// which of its eight steps each point joins, two bytes a point; any other
/// grid, a table of neighbours. None where the grid's cells would far
/// outnumber the points (a header's dimensions, not the scan's).
pub(crate) fn grid_graph(cloud: &PointCloud, grid: &crate::cloud::Grid) -> Option<Graph> {
    let n = cloud.len();
    let cells = grid.cells_for(n)?;
    if is_row_major(grid, n) {
        return Some(Graph::Grid(grid_links(cloud, grid)));
    }
    let mut cell = vec![NONE; cells];
    let (rows, cols) = (grid.rows as usize, grid.cols as usize);
    for (i, (&r, &c)) in grid.row.iter().zip(&grid.col).enumerate().take(n) {
        let (r, c) = (r as usize, c as usize);
        if !cloud.is_valid(i) || r >= rows || c >= cols {
            continue;
        }
        if let Some(slot) = cell.get_mut(r * cols + c) {
            *slot = i as u32;
        }
    }
    let joins = Joins::new(cloud, grid);
    let k = GRID_STEPS.len();
    let mut ids = crate::cloud::filled(n * k, NONE);
    ids.par_chunks_mut(k).enumerate().for_each(|(i, row)| {
        let mut slots = row.iter_mut();
        joins.each(
            i,
            |q| cell.get(q).copied().unwrap_or(NONE),
            |_, q, _| {
                if let Some(slot) = slots.next() {
                    *slot = q;
                }
            },
        );
    });
    Some(Graph::Table(Table { k, ids }))
}

/// Whether every point sits at its own index in a row-major grid that has
/// no other cell.
fn is_row_major(grid: &crate::cloud::Grid, n: usize) -> bool {
    let cols = grid.cols as usize;
    grid.rows as usize * cols == n
        && grid.row.len() == n
        && grid.col.len() == n
        && (0..n).into_par_iter().all(|i| {
            grid.row[i] as usize * cols + grid.col[i] as usize == i && grid.col[i] < grid.cols
        })
}

/// The steps each point of a row-major grid joins.
fn grid_links(cloud: &PointCloud, grid: &crate::cloud::Grid) -> Links {
    let cols = grid.cols as i64;
    let joins = Joins::new(cloud, grid);
    let mut links = vec![0u16; cloud.len()];
    links.par_iter_mut().enumerate().for_each(|(i, l)| {
        joins.each(
            i,
            |q| q as u32,
            |s, _, wrapped| {
                *l |= 1 << s | u16::from(wrapped) << (8 + s);
            },
        );
    });
    Links {
        links,
        offset: GRID_STEPS.map(|(dr, dc)| dr * cols + dc),
        seam: GRID_STEPS.map(|(_, dc)| -dc * cols),
    }
}

/// The grid steps a point joins: to a measurement, not itself, within the
/// gap test.
struct Joins<'a> {
    cloud: &'a PointCloud,
    grid: &'a crate::cloud::Grid,
    /// Which points are measurements, tested once each (not once for
    /// each of the nine points that look at it).
    valid: Vec<bool>,
}

impl<'a> Joins<'a> {
    fn new(cloud: &'a PointCloud, grid: &'a crate::cloud::Grid) -> Joins<'a> {
        let valid = (0..cloud.len())
            .into_par_iter()
            .map(|i| cloud.is_valid(i))
            .collect();
        Joins { cloud, grid, valid }
    }

    fn valid(&self, i: usize) -> bool {
        self.valid.get(i).copied().unwrap_or(false)
    }

    fn at(&self, i: usize) -> Option<[f64; 3]> {
        let c = self.cloud;
        Some([*c.x.get(i)?, *c.y.get(i)?, *c.z.get(i)?])
    }

    /// Calls `join(step, q, wrapped)` for each step of point i that joins
    /// point q (`point_of` maps a cell to its point, [`NONE`] for none;
    /// `wrapped`: the step crosses the column seam).
    fn each(
        &self,
        i: usize,
        point_of: impl Fn(usize) -> u32,
        mut join: impl FnMut(usize, u32, bool),
    ) {
        let (rows, cols) = (i64::from(self.grid.rows), i64::from(self.grid.cols));
        let (Some(&r), Some(&c), Some(p)) =
            (self.grid.row.get(i), self.grid.col.get(i), self.at(i))
        else {
            return;
        };
        if !self.valid(i) {
            return;
        }
        let o = self.cloud.origin.of_point(i).unwrap_or([0.0; 3]);
        let limit2 = GRID_GAP.powi(2) * distance2(p, o);
        let (r, c) = (i64::from(r), i64::from(c));
        for (s, (dr, dc)) in GRID_STEPS.into_iter().enumerate() {
            let (rr, cc) = (r + dr, c + dc);
            if rr < 0 || rr >= rows {
                continue;
            }
            // The column wraps by a step of one: no division per step.
            let wrapped = cc < 0 || cc >= cols;
            let cc = if cc < 0 {
                cc + cols
            } else if cc >= cols {
                cc - cols
            } else {
                cc
            };
            let q = point_of((rr * cols + cc) as usize);
            if q == NONE || q as usize == i || !self.valid(q as usize) {
                continue;
            }
            if self
                .at(q as usize)
                .is_some_and(|d| distance2(d, p) <= limit2)
            {
                join(s, q, wrapped);
            }
        }
    }
}

fn distance2(a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
}

/// No neighbour in a row of the graph.
pub(crate) const NONE: u32 = u32::MAX;

/// The neighbours region growing walks.
pub(crate) enum Graph {
    Table(Table),
    Grid(Links),
}

/// The k nearest of every point (itself left out), as positions: one flat
/// table (4k bytes a point), rows padded with [`NONE`].
pub(crate) struct Table {
    pub k: usize,
    pub ids: Vec<u32>,
}

/// A row-major grid's links: bit s of a point's word, step s of
/// [`GRID_STEPS`] joins; bit 8 + s, that step crosses the column seam.
pub(crate) struct Links {
    links: Vec<u16>,
    /// Index offset of each step inside the grid, and the correction
    /// where it crosses the seam.
    offset: [i64; 8],
    seam: [i64; 8],
}

impl Table {
    fn new(index: &KnnIndex, k: usize) -> Table {
        Table {
            k,
            ids: index.knn_table(k, true),
        }
    }

    /// A table of `points` rows, none joined yet (filled row by row, as a
    /// tiled run does).
    pub fn empty(points: usize, k: usize) -> Table {
        Table {
            k,
            ids: crate::cloud::filled(points * k, NONE),
        }
    }

    /// Point j's row, to fill (None past the end).
    pub fn row_mut(&mut self, j: usize) -> Option<&mut [u32]> {
        self.ids.get_mut(j * self.k..(j + 1) * self.k)
    }
}

impl Graph {
    /// Rows in the graph.
    pub fn len(&self) -> usize {
        match self {
            Graph::Table(t) => t.ids.len() / t.k.max(1),
            Graph::Grid(g) => g.links.len(),
        }
    }

    /// Row j's neighbours, nearest (or edge steps) first; none past the
    /// end.
    pub fn neighbours(&self, j: usize) -> Neighbours<'_> {
        match self {
            Graph::Table(t) => {
                Neighbours::Table(t.ids.get(j * t.k..(j + 1) * t.k).unwrap_or_default().iter())
            }
            Graph::Grid(g) => Neighbours::Grid {
                j: j as i64,
                links: g.links.get(j).copied().unwrap_or(0),
                at: g,
            },
        }
    }
}

/// The neighbours of one row.
pub(crate) enum Neighbours<'a> {
    Table(std::slice::Iter<'a, u32>),
    Grid { j: i64, links: u16, at: &'a Links },
}

impl Iterator for Neighbours<'_> {
    type Item = u32;

    fn next(&mut self) -> Option<u32> {
        match self {
            Neighbours::Table(row) => row.next().copied().filter(|&q| q != NONE),
            Neighbours::Grid { j, links, at } => {
                let steps = *links & 0xff;
                if steps == 0 {
                    return None;
                }
                let s = steps.trailing_zeros() as usize;
                *links &= !(1 << s);
                let seam = if *links >> (8 + s) & 1 == 1 {
                    at.seam[s]
                } else {
                    0
                };
                Some((*j + at.offset[s] + seam) as u32)
            }
        }
    }
}

/// Edges between segments: which segments touch, and how strongly, as
/// (a, b, edges) with a < b, sorted.
pub(crate) fn graph_adjacency(graph: &Graph, seg: &[i32]) -> Vec<(i32, i32, u32)> {
    type Touching = std::collections::HashMap<(i32, i32), u32, PairHash>;
    // Rows in parallel runs, each into its own map (few edges cross
    // segments, so the maps stay small), merged at the end.
    const RUN: usize = 1 << 14;
    let runs = graph.len().div_ceil(RUN);
    let touching = (0..runs)
        .into_par_iter()
        .fold(Touching::default, |mut touching, r| {
            for j in r * RUN..((r + 1) * RUN).min(graph.len()) {
                let a = seg.get(j).copied().unwrap_or(NO_SEGMENT);
                if a == NO_SEGMENT {
                    continue;
                }
                for q in graph.neighbours(j) {
                    let b = seg.get(q as usize).copied().unwrap_or(NO_SEGMENT);
                    if b != NO_SEGMENT && b != a {
                        *touching.entry((a.min(b), a.max(b))).or_insert(0) += 1;
                    }
                }
            }
            touching
        })
        .reduce(Touching::default, |mut a, b| {
            for (pair, c) in b {
                *a.entry(pair).or_insert(0) += c;
            }
            a
        });
    let mut adjacency: Vec<(i32, i32, u32)> =
        touching.into_iter().map(|((a, b), c)| (a, b, c)).collect();
    adjacency.sort_unstable();
    adjacency
}

/// A hash for pairs of segment ids: the graph's own numbers, no
/// adversary, so one multiply (Fibonacci hashing) instead of SipHash,
/// which was a twentieth of a grid run.
type PairHash = std::hash::BuildHasherDefault<Fibonacci>;

#[derive(Default)]
struct Fibonacci(u64);

impl std::hash::Hasher for Fibonacci {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }

    fn write_i32(&mut self, v: i32) {
        self.write_u64(v as u32 as u64);
    }

    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(32) ^ v).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::Grid;

    /// A full turn of a scanner inside a ring wall (720 columns, so the
    /// seam closes), 4 rows, one point that is no measurement and a post
    /// 1 m in front of the wall (a depth jump): the points in row-major
    /// order, or in reverse order (the same grid, not row-major).
    fn ring(reversed: bool) -> PointCloud {
        let (rows, cols) = (4u32, 720u32);
        let mut c = PointCloud {
            origin: crate::SensorOrigin::Single([0.0; 3]),
            ..Default::default()
        };
        let (mut row, mut col) = (Vec::new(), Vec::new());
        for r in 0..rows {
            for q in 0..cols {
                let az = (q as f64 * 0.5).to_radians();
                let range = if (100..104).contains(&q) { 4.0 } else { 5.0 };
                c.x.push(range * az.cos());
                c.y.push(range * az.sin());
                c.z.push(r as f64 * 0.02);
                row.push(r);
                col.push(q);
            }
        }
        c.x[725] = f64::NAN;
        let mut grid = Grid {
            rows,
            cols,
            row,
            col,
        };
        if reversed {
            for v in [&mut c.x, &mut c.y, &mut c.z] {
                v.reverse();
            }
            grid.row.reverse();
            grid.col.reverse();
        }
        c.grid = Some(grid);
        c
    }

    #[test]
    fn a_row_major_grid_keeps_links_with_the_table_s_neighbours() {
        let (dense, shuffled) = (ring(false), ring(true));
        let links = grid_graph(&dense, dense.grid.as_ref().unwrap()).unwrap();
        let table = grid_graph(&shuffled, shuffled.grid.as_ref().unwrap()).unwrap();
        assert!(matches!(links, Graph::Grid(_)) && matches!(table, Graph::Table(_)));
        let n = dense.len();
        let back = |q: u32| (n - 1 - q as usize) as u32;
        for i in 0..n {
            let a: Vec<u32> = links.neighbours(i).collect();
            let b: Vec<u32> = table.neighbours(n - 1 - i).map(back).collect();
            assert_eq!(a, b, "point {i}");
        }
        // The seam joins (column 0 to 719), the depth jump and the point
        // that is no measurement do not.
        assert!(links.neighbours(0).any(|q| q == 719));
        assert!(!links.neighbours(99).any(|q| q == 100));
        assert_eq!(links.neighbours(725).count(), 0);
        assert!(!links.neighbours(724).any(|q| q == 725));
        assert_eq!(links.neighbours(n).count(), 0, "past the end");
    }
}
