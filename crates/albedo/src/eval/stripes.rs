//! Stripes between the beams of a spinning scanner: a label-free measure of
//! how well per-beam gains are calibrated.

use crate::cloud::Grid;

/// The median |Δ ln value| between vertically adjacent cells of an
/// organized frame (rows r and r + 1 of one column: neighbouring beams) that
/// lie on one surface, their ranges within `max_range_step` (relative).
/// Differing beam gains add to it; a flat surface with equal gains leaves
/// only the noise. `None` with no such pair.
pub fn stripe_contrast(
    grid: &Grid,
    value: &[f64],
    range: &[f32],
    max_range_step: f64,
) -> Option<f64> {
    let cols = grid.cols as usize;
    let mut at = vec![u32::MAX; grid.rows as usize * cols];
    for (i, (&r, &c)) in grid.row.iter().zip(&grid.col).enumerate() {
        if let Some(cell) = at.get_mut(r as usize * cols + c as usize) {
            *cell = i as u32;
        }
    }
    let usable = |i: usize| value[i] > 0.0 && value[i].is_finite() && range[i] > 0.0;
    let mut d: Vec<f64> = (0..at.len().saturating_sub(cols))
        .filter_map(|p| {
            let (i, j) = (at[p], at[p + cols]);
            if i == u32::MAX || j == u32::MAX {
                return None;
            }
            let (i, j) = (i as usize, j as usize);
            let (ri, rj) = (range[i] as f64, range[j] as f64);
            (usable(i) && usable(j) && ((ri - rj) / ri).abs() < max_range_step)
                .then(|| (value[i].ln() - value[j].ln()).abs())
        })
        .collect();
    if d.is_empty() {
        return None;
    }
    let mid = d.len() / 2;
    Some(*d.select_nth_unstable_by(mid, f64::total_cmp).1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_gain_on_every_other_beam_shows_as_stripes() {
        let (rows, cols) = (8u32, 50u32);
        let grid = Grid {
            rows,
            cols,
            row: (0..rows * cols).map(|i| i / cols).collect(),
            col: (0..rows * cols).map(|i| i % cols).collect(),
        };
        let range = vec![10.0f32; (rows * cols) as usize];
        let flat = vec![0.3f64; range.len()];
        let striped: Vec<f64> = (0..range.len())
            .map(|i| {
                if (i as u32 / cols).is_multiple_of(2) {
                    0.3
                } else {
                    0.3 * 1.2
                }
            })
            .collect();
        assert_eq!(stripe_contrast(&grid, &flat, &range, 0.03), Some(0.0));
        let s = stripe_contrast(&grid, &striped, &range, 0.03).unwrap();
        assert!((s - 1.2f64.ln()).abs() < 1e-9, "{s}");
        // Neighbours across a depth jump are not compared: with every other
        // beam on a farther surface, no pair is left.
        let far: Vec<f32> = (0..range.len())
            .map(|i| {
                if (i as u32 / cols).is_multiple_of(2) {
                    10.0
                } else {
                    20.0
                }
            })
            .collect();
        assert_eq!(stripe_contrast(&grid, &striped, &far, 0.03), None);
    }
}
