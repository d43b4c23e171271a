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
    let graph = Graph::new(&index, k);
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

/// The grid graph, a row for every point of the cloud in its order (none
/// for a point that is not a measurement; columns wrap, as a full turn of
/// a terrestrial scanner does; the gap test cuts the seam where it does
/// not close). None where the grid's cells would far outnumber the points
/// (a header's dimensions, not the scan's).
pub(crate) fn grid_graph(cloud: &PointCloud, grid: &crate::cloud::Grid) -> Option<Graph> {
    let (rows, cols) = (grid.rows as usize, grid.cols as usize);
    let n = cloud.len();
    let cells = grid.cells_for(n)?;
    let mut cell = vec![NONE; cells];
    for (i, (&r, &c)) in grid.row.iter().zip(&grid.col).enumerate().take(n) {
        let (r, c) = (r as usize, c as usize);
        if !cloud.is_valid(i) || r >= rows || c >= cols {
            continue;
        }
        if let Some(slot) = cell.get_mut(r * cols + c) {
            *slot = i as u32;
        }
    }
    let at = |i: usize| [cloud.x[i], cloud.y[i], cloud.z[i]];
    let range = |i: usize| {
        let o = cloud.origin.of_point(i).unwrap_or([0.0; 3]);
        ((cloud.x[i] - o[0]).powi(2) + (cloud.y[i] - o[1]).powi(2) + (cloud.z[i] - o[2]).powi(2))
            .sqrt()
    };
    let k = GRID_STEPS.len();
    let mut ids = crate::cloud::filled(n * k, NONE);
    ids.par_chunks_mut(k).enumerate().for_each(|(i, row)| {
        let (Some(&r), Some(&c)) = (grid.row.get(i), grid.col.get(i)) else {
            return;
        };
        if !cloud.is_valid(i) {
            return;
        }
        let (r, c) = (i64::from(r), i64::from(c));
        let p = at(i);
        let limit2 = (GRID_GAP * range(i)).powi(2);
        let mut slots = row.iter_mut();
        for (dr, dc) in GRID_STEPS {
            // The column wraps by a step of one: no division per step.
            let (rr, cc) = (r + dr, wrap(c + dc, cols as i64));
            if rr < 0 || rr >= rows as i64 {
                continue;
            }
            let q = cell
                .get(rr as usize * cols + cc as usize)
                .copied()
                .unwrap_or(NONE);
            if q == NONE || q as usize == i {
                continue;
            }
            let d = at(q as usize);
            let gap2 = (d[0] - p[0]).powi(2) + (d[1] - p[1]).powi(2) + (d[2] - p[2]).powi(2);
            if gap2 <= limit2 {
                if let Some(slot) = slots.next() {
                    *slot = q;
                }
            }
        }
    });
    Some(Graph { k, ids })
}

/// Column `c`, one step past either edge of `cols` columns at most, on
/// the circle.
fn wrap(c: i64, cols: i64) -> i64 {
    if c < 0 {
        c + cols
    } else if c >= cols {
        c - cols
    } else {
        c
    }
}

/// No neighbour in a row of the graph.
pub(crate) const NONE: u32 = u32::MAX;

/// The k nearest of every point (itself left out), as sorted positions:
/// one flat table (4k bytes a point), rows padded with [`NONE`].
pub(crate) struct Graph {
    pub k: usize,
    pub ids: Vec<u32>,
}

impl Graph {
    fn new(index: &KnnIndex, k: usize) -> Graph {
        Graph {
            k,
            ids: index.knn_table(k, true),
        }
    }

    /// A graph of `points` rows, none joined yet (filled row by row, as a
    /// tiled run does).
    pub fn empty(points: usize, k: usize) -> Graph {
        Graph {
            k,
            ids: crate::cloud::filled(points * k, NONE),
        }
    }

    /// Point j's neighbours (empty past the end).
    pub fn row(&self, j: usize) -> &[u32] {
        self.ids.get(j * self.k..(j + 1) * self.k).unwrap_or(&[])
    }

    /// Point j's row, to fill (None past the end).
    pub fn row_mut(&mut self, j: usize) -> Option<&mut [u32]> {
        self.ids.get_mut(j * self.k..(j + 1) * self.k)
    }

    /// Rows in the graph.
    pub fn len(&self) -> usize {
        self.ids.len() / self.k.max(1)
    }

    pub fn neighbours(&self, j: usize) -> impl Iterator<Item = &u32> {
        self.row(j).iter().take_while(|&&q| q != NONE)
    }
}

/// Edges between segments: which segments touch, and how strongly, as
/// (a, b, edges) with a < b, sorted.
pub(crate) fn graph_adjacency(graph: &Graph, seg: &[i32]) -> Vec<(i32, i32, u32)> {
    type Touching = std::collections::HashMap<(i32, i32), u32>;
    // Rows in parallel runs, each into its own map (few edges cross
    // segments, so the maps stay small), merged at the end.
    const RUN: usize = 1 << 14;
    let touching = graph
        .ids
        .par_chunks(graph.k.max(1) * RUN)
        .enumerate()
        .fold(Touching::new, |mut touching, (r, rows)| {
            for (j, row) in rows.chunks(graph.k.max(1)).enumerate() {
                let a = seg.get(r * RUN + j).copied().unwrap_or(NO_SEGMENT);
                if a == NO_SEGMENT {
                    continue;
                }
                for &q in row.iter().take_while(|&&q| q != NONE) {
                    let b = seg.get(q as usize).copied().unwrap_or(NO_SEGMENT);
                    if b != NO_SEGMENT && b != a {
                        *touching.entry((a.min(b), a.max(b))).or_insert(0) += 1;
                    }
                }
            }
            touching
        })
        .reduce(Touching::new, |mut a, b| {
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
