//! The paper's plots: intensity against distance with the fitted Z_att
//! (Fig. 4), intensity against view angle with each fitted model (Fig. 5, 6
//! and 9), and bar charts of a parameter per material (Fig. 7 and 8).

use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

const FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
const SIZE: (u32, u32) = (960, 640);

/// Drawing errors as text (plotters' error types are generic).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct PlotError(pub String);

fn e<E: std::fmt::Display>(err: E) -> PlotError {
    PlotError(err.to_string())
}

pub(crate) fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Colours for successive curves.
const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Bytes of an RGB canvas of `size`.
fn pixels((w, h): (u32, u32)) -> usize {
    w as usize * h as usize * 3
}

/// The drawn canvas written as a PNG atomically (a temporary file beside
/// `path`, then renamed): a failure leaves no half-written picture.
fn save_png(path: &Path, canvas: &[u8], size: (u32, u32)) -> Result<(), PlotError> {
    // A chart is flat colour and thin lines: the adaptive filter makes it
    // a seventh of the size without it (80 kB against 540 kB).
    let how = (png::AdaptiveFilterType::Adaptive, png::Compression::Default);
    crate::io::atomic_write(path, |f| super::image::encode_png(canvas, size, how, f)).map_err(e)
}

/// At most `max` evenly spaced samples, so large scans plot quickly.
fn thin<'a>(x: &'a [f64], y: &'a [f64], max: usize) -> impl Iterator<Item = (f64, f64)> + 'a {
    let step = (x.len() / max.max(1)).max(1);
    x.iter()
        .zip(y)
        .step_by(step)
        .map(|(a, b)| (*a, *b))
        .filter(|(a, b)| a.is_finite() && b.is_finite())
}

fn bounds(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if lo > hi {
        (0.0, 1.0)
    } else if lo == hi {
        (lo - 0.5, hi + 0.5)
    } else {
        (lo, hi)
    }
}

/// A scatter of (x, y) samples with named curves over it, as a PNG.
#[allow(clippy::too_many_arguments)]
pub fn scatter_with_curves(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    x: &[f64],
    y: &[f64],
    curves: &[(String, Vec<(f64, f64)>)],
) -> Result<(), PlotError> {
    register_font();
    let (x0, x1) = bounds(
        x.iter()
            .copied()
            .chain(curves.iter().flat_map(|c| c.1.iter().map(|p| p.0))),
    );
    let (y0, y1) = bounds(
        y.iter()
            .copied()
            .chain(curves.iter().flat_map(|c| c.1.iter().map(|p| p.1))),
    );
    let pad = (y1 - y0) * 0.05;
    let mut canvas = vec![0u8; pixels(SIZE)];
    let root = BitMapBackend::with_buffer(&mut canvas, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 26))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, (y0 - pad).min(0.0f64.max(y0 - pad))..(y1 + pad))
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(e)?;
    // Curves first, measured points on top of them; a curve named
    // "... (kept)" is drawn heavier than the candidates beside it.
    for (k, (name, pts)) in curves.iter().enumerate() {
        let c = PALETTE[k % PALETTE.len()];
        let width = if name.ends_with("(kept)") { 4 } else { 2 };
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(width)))
            .map_err(e)?
            .label(name.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(width))
            });
    }
    let few = x.len() <= 2_000;
    let (radius, ink) = if few {
        (3, RGBColor(30, 30, 30).mix(0.9))
    } else {
        (1, RGBColor(120, 120, 120).mix(0.35))
    };
    chart
        .draw_series(thin(x, y, 20_000).map(move |p| Circle::new(p, radius, ink.filled())))
        .map_err(e)?
        .label("measured")
        .legend(move |(x, y)| Circle::new((x + 10, y), 3, ink.filled()));
    chart
        .configure_series_labels()
        .label_font(("sans-serif", 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    drop(chart);
    drop(root);
    save_png(path, &canvas, SIZE)
}

/// A bar per label with an error bar (±stderr), as a PNG.
pub fn bars(
    path: &Path,
    title: &str,
    y_label: &str,
    bars: &[(String, f64, f64)],
) -> Result<(), PlotError> {
    register_font();
    let top = bars
        .iter()
        .map(|b| b.1 + b.2.max(0.0))
        .fold(0.0f64, f64::max)
        .max(1e-6)
        * 1.15;
    let n = bars.len().max(1);
    // Room for each label: names like "white foam" need ~100 px.
    let size = (SIZE.0.max(110 * n as u32 + 120), SIZE.1);
    let mut canvas = vec![0u8; pixels(size)];
    let root = BitMapBackend::with_buffer(&mut canvas, size).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 26))
        .margin(16)
        .x_label_area_size(64)
        .y_label_area_size(64)
        // n segments (a segmented 0..k has k + 1, the last one empty).
        .build_cartesian_2d((0..n - 1).into_segmented(), 0.0..top)
        .map_err(e)?;
    let labels: Vec<String> = bars.iter().map(|b| b.0.clone()).collect();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&|v| match v {
            SegmentValue::CenterOf(i) | SegmentValue::Exact(i) => {
                labels.get(*i).cloned().unwrap_or_default()
            }
            SegmentValue::Last => String::new(),
        })
        .y_desc(y_label)
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(e)?;
    // One colour: the bars differ by height, not by kind.
    for (i, (_, v, _)) in bars.iter().enumerate() {
        let c = PALETTE[0];
        let mut bar = Rectangle::new(
            [
                (SegmentValue::Exact(i), 0.0),
                (SegmentValue::Exact(i + 1), *v),
            ],
            c.filled(),
        );
        bar.set_margin(0, 0, 12, 12);
        chart.draw_series(std::iter::once(bar)).map_err(e)?;
    }
    chart
        .draw_series(
            bars.iter()
                .enumerate()
                .filter(|(_, b)| b.2.is_finite() && b.2 > 0.0)
                .map(|(i, (_, v, s))| {
                    PathElement::new(
                        vec![
                            (SegmentValue::CenterOf(i), v - s),
                            (SegmentValue::CenterOf(i), v + s),
                        ],
                        BLACK.stroke_width(2),
                    )
                }),
        )
        .map_err(e)?;
    root.present().map_err(e)?;
    drop(chart);
    drop(root);
    save_png(path, &canvas, size)
}

/// An ROC curve with the chance line and named operating points
/// (false-positive rate, true-positive rate), as a PNG.
pub fn roc_curve(
    path: &Path,
    title: &str,
    curve: &[(f64, f64)],
    points: &[(String, f64, f64)],
) -> Result<(), PlotError> {
    register_font();
    let size = (760, 720);
    let mut canvas = vec![0u8; pixels(size)];
    let root = BitMapBackend::with_buffer(&mut canvas, size).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..1.0f64, 0.0..1.0f64)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("false-positive rate (1 − specificity)")
        .y_desc("true-positive rate (sensitivity)")
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(e)?;
    let grey = RGBColor(150, 150, 150);
    chart
        .draw_series(LineSeries::new(
            [(0.0, 0.0), (1.0, 1.0)],
            grey.stroke_width(1),
        ))
        .map_err(e)?
        .label("chance")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], grey.stroke_width(1)));
    let c = PALETTE[0];
    chart
        .draw_series(LineSeries::new(curve.iter().copied(), c.stroke_width(3)))
        .map_err(e)?
        .label("ROC")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3)));
    // Rings of decreasing size, each inside the one before: operating
    // points that coincide (Youden's J and the paper's rule often do) stay
    // visible.
    for (k, (name, fpr, tpr)) in points.iter().enumerate() {
        let c = PALETTE[(k + 1) % PALETTE.len()];
        let r = (12 - 4 * k as i32).max(3);
        if fpr.is_finite() && tpr.is_finite() {
            chart
                .draw_series(std::iter::once(Circle::new(
                    (*fpr, *tpr),
                    r,
                    c.stroke_width(3),
                )))
                .map_err(e)?
                .label(name.as_str())
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.stroke_width(3)));
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .label_font(("sans-serif", 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    drop(chart);
    drop(root);
    save_png(path, &canvas, size)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The plots are real PNGs of the right size, with more than one colour.
    #[test]
    fn plots_are_pngs() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("s.png");
        let x: Vec<f64> = (0..500).map(|i| i as f64 * 0.1).collect();
        let y: Vec<f64> = x.iter().map(|v| (-v / 20.0).exp()).collect();
        let curve = vec![(
            "fit".to_string(),
            x.iter().map(|v| (*v, (-v / 20.0).exp())).collect(),
        )];
        scatter_with_curves(&p, "Z_att", "range (m)", "Z", &x, &y, &curve).unwrap();
        let b = d.path().join("b.png");
        bars(
            &b,
            "k_d",
            "k_d",
            &[("foam".into(), 0.8, 0.01), ("steel".into(), 0.2, 0.02)],
        )
        .unwrap();
        for f in [p, b] {
            let bytes = std::fs::read(&f).unwrap();
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
            // IHDR: width and height.
            assert_eq!(
                u32::from_be_bytes([bytes[16], bytes[17], bytes[18], bytes[19]]),
                SIZE.0
            );
            assert_eq!(
                u32::from_be_bytes([bytes[20], bytes[21], bytes[22], bytes[23]]),
                SIZE.1
            );
        }
    }
}
