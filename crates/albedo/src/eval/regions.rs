//! How well one segment captures an object: the best single segment's
//! intersection over union with the object's true points.

/// The segment (0..count) with the highest IoU against the points marked
/// `Some(true)` (`None`: unlabelled, counted in no segment's union), and
/// that IoU; (0, NaN) without segments.
pub fn best_region(segment: &[i32], class: &[Option<bool>], count: usize) -> (usize, f64) {
    let mut overlap = RegionOverlap::new(count);
    overlap.add(segment, class);
    overlap.best()
}

/// The counts behind [`best_region`], added chunk by chunk.
#[derive(Clone, Debug)]
pub struct RegionOverlap {
    inter: Vec<usize>,
    size: Vec<usize>,
    positives: usize,
}

impl RegionOverlap {
    pub fn new(count: usize) -> RegionOverlap {
        RegionOverlap {
            inter: vec![0; count],
            size: vec![0; count],
            positives: 0,
        }
    }

    pub fn add(&mut self, segment: &[i32], class: &[Option<bool>]) {
        let count = self.size.len();
        self.positives += class.iter().filter(|c| **c == Some(true)).count();
        for (&s, c) in segment.iter().zip(class) {
            if let Some(s) = usize::try_from(s).ok().filter(|&s| s < count) {
                self.size[s] += 1;
                if *c == Some(true) {
                    self.inter[s] += 1;
                }
            }
        }
    }

    /// The true points seen so far.
    pub fn positives(&self) -> usize {
        self.positives
    }

    /// (segment, IoU) of the best segment; (0, NaN) where there is none.
    pub fn best(&self) -> (usize, f64) {
        (0..self.size.len())
            .map(|s| {
                let union = (self.size[s] + self.positives - self.inter[s]).max(1);
                (s, self.inter[s] as f64 / union as f64)
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or((0, f64::NAN))
    }

    /// Segments holding at least one true point.
    pub fn touched(&self) -> usize {
        self.inter.iter().filter(|&&c| c > 0).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_segment_that_covers_most_of_the_object_and_little_else_wins() {
        let seg = [0, 0, 0, 1, 1, 1, -1];
        let class = [
            Some(true),
            Some(true),
            Some(false),
            Some(true),
            Some(false),
            Some(false),
            Some(true),
        ];
        let (s, iou) = best_region(&seg, &class, 2);
        assert_eq!(s, 0);
        assert!((iou - 2.0 / 5.0).abs() < 1e-12, "{iou}");
        assert!(best_region(&[], &[], 0).1.is_nan());
    }
}
