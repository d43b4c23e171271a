//! Colour-mapped pictures of a cloud: any field, in a panorama (the scan's
//! azimuth and elevation, as the paper's Fig. 10–12), from the top, from the
//! front or in perspective, with a colour bar and a title.

use super::plots::{register_font, PlotError};
use plotters::prelude::*;
use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum View {
    /// Azimuth across, elevation up, as seen from the sensor (or the scan grid).
    #[default]
    Panorama,
    /// x across, y up.
    Top,
    /// Looking horizontally from the sensor toward the cloud's centre, z up.
    Front,
    /// A pinhole camera at the sensor looking at the cloud's centre.
    Perspective,
}

impl View {
    pub fn from_name(s: &str) -> Option<View> {
        Some(match s {
            "panorama" => View::Panorama,
            "top" => View::Top,
            "front" => View::Front,
            "perspective" => View::Perspective,
            _ => return None,
        })
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Colormap {
    /// MATLAB's jet: 0 blue, 1 red, as the paper's k_d maps.
    #[default]
    Jet,
    Turbo,
    Viridis,
    Gray,
}

impl Colormap {
    pub fn from_name(s: &str) -> Option<Colormap> {
        Some(match s {
            "jet" => Colormap::Jet,
            "turbo" => Colormap::Turbo,
            "viridis" => Colormap::Viridis,
            "gray" | "grey" => Colormap::Gray,
            _ => return None,
        })
    }

    /// The colour of `t` in [0, 1] (clamped).
    pub fn rgb(self, t: f64) -> [u8; 3] {
        let t = if t.is_finite() {
            t.clamp(0.0, 1.0)
        } else {
            0.0
        };
        match self {
            Colormap::Jet => {
                // Piecewise linear: dark blue, blue, cyan, yellow, red, dark red.
                let ch = |c: f64| (1.5 - (4.0 * t - c).abs()).clamp(0.0, 1.0);
                [
                    (ch(3.0) * 255.0) as u8,
                    (ch(2.0) * 255.0) as u8,
                    (ch(1.0) * 255.0) as u8,
                ]
            }
            Colormap::Turbo => colorous::TURBO.eval_continuous(t).into_array(),
            Colormap::Viridis => colorous::VIRIDIS.eval_continuous(t).into_array(),
            Colormap::Gray => {
                let v = (t * 255.0) as u8;
                [v, v, v]
            }
        }
    }
}

#[derive(Clone, Debug)]
pub struct RenderOptions {
    pub view: View,
    pub colormap: Colormap,
    /// Values mapped to the ends of the colour bar; None: the 1st and 99th percentiles.
    pub range: Option<(f64, f64)>,
    /// Width of the picture of the cloud (pixels), without the colour bar.
    pub width: u32,
    pub title: String,
    /// The colour bar's caption (the field name).
    pub label: String,
    /// Values are category ids (segments, materials): each id gets a colour
    /// of a categorical palette instead of a place on the colour map, and
    /// negative ids are grey.
    pub categorical: bool,
    /// With `categorical`: (id, name) pairs drawn as a legend instead of the colour bar.
    pub legend: Vec<(i64, String)>,
}

/// Nineteen distinguishable colours (Tableau 10, then Set 1), cycled over
/// category ids.
pub(super) fn category_colour(id: f64) -> Option<[u8; 3]> {
    if !id.is_finite() || id < 0.0 {
        return None;
    }
    let (a, b) = (colorous::TABLEAU10, colorous::SET1);
    let k = (id as u64 % (a.len() + b.len()) as u64) as usize;
    Some(if k < a.len() { a[k] } else { b[k - a.len()] }.into_array())
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            view: View::Panorama,
            colormap: Colormap::Jet,
            range: None,
            width: 1400,
            title: String::new(),
            label: String::new(),
            categorical: false,
            legend: Vec::new(),
        }
    }
}

/// What was drawn.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct RenderStats {
    pub width: u32,
    pub height: u32,
    /// Points with a finite value drawn (others are grey).
    pub coloured: usize,
    pub grey: usize,
    pub range: (f64, f64),
}

const BAR: u32 = 140;
const TITLE: u32 = 44;
const MARGIN: u32 = 10;

/// The mean of the valid points.
fn centre_of(cloud: &crate::PointCloud) -> [f64; 3] {
    let (mut s, mut c) = ([0.0; 3], 0usize);
    for i in (0..cloud.len()).filter(|&i| cloud.is_valid(i)) {
        s[0] += cloud.x[i];
        s[1] += cloud.y[i];
        s[2] += cloud.z[i];
        c += 1;
    }
    s.map(|v| v / c.max(1) as f64)
}

/// The horizontal look direction: from the sensor to the centre.
fn look_direction(sensor: Option<[f64; 3]>, centre: [f64; 3]) -> [f64; 2] {
    match sensor {
        Some(o) => {
            let d = [centre[0] - o[0], centre[1] - o[1]];
            let l = d[0].hypot(d[1]);
            if l > 1e-9 {
                [d[0] / l, d[1] / l]
            } else {
                [1.0, 0.0]
            }
        }
        None => [0.0, 1.0],
    }
}

/// Rows count down from the top beam on some sensors (Ouster) and up from
/// the bottom one on others: true when the higher half of the rows looks
/// higher (so it is drawn on top).
fn rows_count_up(cloud: &crate::PointCloud, g: &crate::cloud::Grid) -> bool {
    let half = g.rows / 2;
    let (mut upper, mut lower) = ((0.0, 0usize), (0.0, 0usize));
    for i in (0..cloud.len()).filter(|&i| cloud.is_valid(i)) {
        let o = cloud.origin.of_point(i).unwrap_or([0.0; 3]);
        let d = [cloud.x[i] - o[0], cloud.y[i] - o[1], cloud.z[i] - o[2]];
        let el = d[2].atan2(d[0].hypot(d[1]));
        let side = if g.row[i] < half {
            &mut upper
        } else {
            &mut lower
        };
        side.0 += el;
        side.1 += 1;
    }
    upper.1 > 0 && lower.1 > 0 && upper.0 / (upper.1 as f64) < lower.0 / (lower.1 as f64)
}

/// How the points of one view are projected.
struct Projection {
    view: View,
    /// An organized scan without an origin is drawn on its own grid.
    grid_panorama: bool,
    rows_up: bool,
    /// The first point's sensor, the centre and the look direction.
    sensor: Option<[f64; 3]>,
    centre: [f64; 3],
    look: [f64; 2],
}

impl Projection {
    fn point(&self, cloud: &crate::PointCloud, i: usize) -> Option<[f64; 3]> {
        if !cloud.is_valid(i) {
            return None;
        }
        let (p, look, centre) = ([cloud.x[i], cloud.y[i], cloud.z[i]], self.look, self.centre);
        match self.view {
            View::Panorama if self.grid_panorama => {
                let g = cloud.grid.as_ref()?;
                let row = g.row[i] as f64;
                Some([g.col[i] as f64, if self.rows_up { row } else { -row }, 0.0])
            }
            View::Panorama => {
                let o = cloud.origin.of_point(i)?;
                let d = [p[0] - o[0], p[1] - o[1], p[2] - o[2]];
                let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let az = d[1].atan2(d[0]);
                let el = d[2].atan2(d[0].hypot(d[1]));
                // Azimuth grows to the left as seen from the sensor.
                Some([-az, el, r])
            }
            View::Top => Some([p[0], p[1], -p[2]]),
            View::Front => {
                let o = self
                    .sensor
                    .unwrap_or([centre[0], centre[1] - 1.0, centre[2]]);
                let rel = [p[0] - o[0], p[1] - o[1]];
                let depth = rel[0] * look[0] + rel[1] * look[1];
                let u = rel[0] * look[1] - rel[1] * look[0];
                Some([u, p[2], depth])
            }
            View::Perspective => {
                let o = self
                    .sensor
                    .unwrap_or([centre[0], centre[1] - 10.0, centre[2] + 5.0]);
                let rel = [p[0] - o[0], p[1] - o[1], p[2] - o[2]];
                let depth = rel[0] * look[0] + rel[1] * look[1];
                if depth <= 1e-3 {
                    return None;
                }
                let u = (rel[0] * look[1] - rel[1] * look[0]) / depth;
                Some([u, rel[2] / depth, depth])
            }
        }
    }
}

/// Projects every finite point to (u, v, depth), u right and v up, in any unit.
fn project(cloud: &crate::PointCloud, view: View) -> Vec<Option<[f64; 3]>> {
    let centre = centre_of(cloud);
    let sensor = (0..cloud.len()).find_map(|i| cloud.origin.of_point(i));
    let grid_panorama = view == View::Panorama && sensor.is_none() && cloud.grid.is_some();
    let rows_up = cloud
        .grid
        .as_ref()
        .filter(|_| grid_panorama)
        .is_some_and(|g| rows_count_up(cloud, g));
    let projection = Projection {
        view,
        grid_panorama,
        rows_up,
        sensor,
        centre,
        look: look_direction(sensor, centre),
    };
    let mut uv: Vec<Option<[f64; 3]>> = (0..cloud.len())
        .map(|i| projection.point(cloud, i))
        .collect();
    if view == View::Panorama && !grid_panorama {
        trim_stray_returns(&mut uv);
        turn_seam_to_the_edges(&mut uv);
    }
    uv
}

/// A few stray returns far above or below the beams (0.2 % each side) are
/// left out of a panorama, so that they do not squash the scan into a
/// thin band.
fn trim_stray_returns(uv: &mut [Option<[f64; 3]>]) {
    let el: Vec<f64> = uv.iter().flatten().map(|p| p[1]).collect();
    let (el_lo, el_hi) = (quantile(&el, 0.002), quantile(&el, 0.998));
    for p in uv.iter_mut() {
        if p.is_some_and(|q| q[1] < el_lo || q[1] > el_hi) {
            *p = None;
        }
    }
}

/// A panorama that spans the ±180° seam is turned so that its widest
/// empty azimuth sector is at the edges.
fn turn_seam_to_the_edges(uv: &mut [Option<[f64; 3]>]) {
    let mut used = [false; 360];
    for p in uv.iter().flatten() {
        let b = ((p[0].to_degrees() + 180.0).floor() as i64).rem_euclid(360) as usize;
        used[b] = true;
    }
    let (mut best, mut run, mut best_end) = (0, 0, 0);
    for k in 0..720 {
        if used[k % 360] {
            run = 0;
        } else {
            run += 1;
            if run > best {
                best = run;
                best_end = k % 360;
            }
        }
    }
    if best > 0 && best < 360 {
        // Rotate so that the first used sector after the gap is at −180°.
        let shift = (best_end as f64 + 1.0).to_radians();
        for p in uv.iter_mut().flatten() {
            let mut a = p[0] - shift;
            while a < -std::f64::consts::PI {
                a += std::f64::consts::TAU;
            }
            while a >= std::f64::consts::PI {
                a -= std::f64::consts::TAU;
            }
            p[0] = a;
        }
    }
}

/// The `q`-quantile of the finite values.
fn quantile(values: &[f64], q: f64) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    let k = ((v.len() - 1) as f64 * q).round() as usize;
    let (_, x, _) = v.select_nth_unstable_by(k, f64::total_cmp);
    *x
}

/// The frame of the picture: the projected points' bounds and the
/// picture's size in pixels.
struct Frame {
    lo: [f64; 2],
    hi: [f64; 2],
    span: [f64; 2],
    w: u32,
    h: u32,
}

impl Frame {
    fn of(uv: &[Option<[f64; 3]>], options: &RenderOptions) -> Result<Frame, PlotError> {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in uv.iter().flatten() {
            for a in 0..2 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        if lo[0] > hi[0] {
            return Err(PlotError("no point to draw".into()));
        }
        let span = [(hi[0] - lo[0]).max(1e-9), (hi[1] - lo[1]).max(1e-9)];
        let w = options.width.clamp(64, 8000);
        let h = ((w as f64 * span[1] / span[0]).round() as u32).clamp(48, 4000);
        // A spinning scanner's panorama is 360° wide and ~25° high: stretch it
        // so that its rings stay visible.
        let h = if options.view == View::Panorama {
            h.max(w / 4)
        } else {
            h
        };
        Ok(Frame { lo, hi, span, w, h })
    }

    fn pixel(&self, p: &[f64; 3]) -> (i64, i64) {
        let px = ((p[0] - self.lo[0]) / self.span[0] * (self.w - 1) as f64).round() as i64;
        let py = ((self.hi[1] - p[1]) / self.span[1] * (self.h - 1) as f64).round() as i64;
        (px, py)
    }
}

/// The values at the ends of the colour map: the given range, else the
/// 1st and 99th percentiles (a unit range around a constant).
fn value_range(values: &[f64], options: &RenderOptions) -> (f64, f64) {
    let (vlo, vhi) = options
        .range
        .filter(|_| !options.categorical)
        .unwrap_or_else(|| (quantile(values, 0.01), quantile(values, 0.99)));
    if vlo.is_finite() && vhi.is_finite() && vhi > vlo {
        (vlo, vhi)
    } else if vlo.is_finite() {
        (vlo - 0.5, vlo + 0.5)
    } else {
        (0.0, 1.0)
    }
}

/// Splats every projected point in its colour (grey without a value),
/// nearer points over farther ones.
fn splat(
    uv: &[Option<[f64; 3]>],
    values: &[f64],
    frame: &Frame,
    options: &RenderOptions,
    stats: &mut RenderStats,
) -> Vec<u8> {
    let (w, h) = (frame.w, frame.h);
    let (vlo, vhi) = stats.range;
    let drawn = uv.iter().flatten().count();
    // Splat radius: fill the gaps between points at the picture's density.
    let radius = (((w as f64 * h as f64) / drawn.max(1) as f64).sqrt() / 2.0)
        .ceil()
        .clamp(0.0, 4.0) as i64;
    // A spinning scanner's beams are rows of the panorama with empty rows
    // between them: splats as tall as half the beam spacing close the gaps.
    let band_radius = if options.view == View::Panorama {
        beam_gap_radius(uv, frame).map(|r| r.max(radius))
    } else {
        [radius; GAP_BANDS]
    };
    let mut depth = vec![f32::INFINITY; (w * h) as usize];
    let mut image = vec![255u8; (w * h * 3) as usize];
    for (p, &v) in uv.iter().zip(values) {
        let Some(p) = p else { continue };
        let (px, py) = frame.pixel(p);
        let colour = match (options.categorical, v.is_finite()) {
            (true, _) => category_colour(v),
            (false, true) => Some(options.colormap.rgb((v - vlo) / (vhi - vlo))),
            (false, false) => None,
        };
        let colour = match colour {
            Some(c) => {
                stats.coloured += 1;
                c
            }
            None => {
                stats.grey += 1;
                [170, 170, 170]
            }
        };
        let radius_y = band_radius[band_of(py, h)];
        for dy in -radius_y..=radius_y {
            for dx in -radius..=radius {
                let (x, y) = (px + dx, py + dy);
                if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
                    continue;
                }
                let k = (y * w as i64 + x) as usize;
                // Nearer points win; the point's own pixel beats a neighbour's splat.
                let d = p[2] as f32 + (dx.abs() + dy.abs()) as f32 * 1e-3;
                if d < depth[k] {
                    depth[k] = d;
                    image[3 * k..3 * k + 3].copy_from_slice(&colour);
                }
            }
        }
    }
    image
}

/// Bands of rows over which the beam spacing is measured apart (a
/// spinning scanner's lower beams are often spaced wider than its upper).
const GAP_BANDS: usize = 8;

/// Per band of rows, half the typical vertical spacing of points within
/// one pixel column: on a panorama, the spacing of the beams (which wobble
/// across rows, so the rows themselves do not show it); 0 where points are
/// dense.
fn beam_gap_radius(uv: &[Option<[f64; 3]>], frame: &Frame) -> [i64; GAP_BANDS] {
    let mut pixels: Vec<(i64, i64)> = uv.iter().flatten().map(|p| frame.pixel(p)).collect();
    pixels.sort_unstable();
    pixels.dedup();
    let mut gaps: Vec<Vec<i64>> = vec![Vec::new(); GAP_BANDS];
    for w in pixels.windows(2).filter(|w| w[0].0 == w[1].0) {
        gaps[band_of(w[0].1, frame.h)].push(w[1].1 - w[0].1);
    }
    let mut out = [0i64; GAP_BANDS];
    for (o, g) in out.iter_mut().zip(gaps.iter_mut()) {
        if !g.is_empty() {
            let mid = g.len() / 2;
            *o = (*g.select_nth_unstable(mid).1 / 2).clamp(0, 8);
        }
    }
    out
}

fn band_of(py: i64, h: u32) -> usize {
    ((py.max(0) as usize * GAP_BANDS) / h.max(1) as usize).min(GAP_BANDS - 1)
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

fn draw_err<E: std::error::Error + Send + Sync>(err: DrawingAreaErrorKind<E>) -> PlotError {
    PlotError(err.to_string())
}

/// The legend of a categorical picture: a swatch and a name per id;
/// returns the y below it.
fn draw_legend(root: &Area, w: u32, legend: &[(i64, String)]) -> Result<i32, PlotError> {
    let bx = (w + 2 * MARGIN + 10) as i32;
    for (k, (id, name)) in legend.iter().enumerate() {
        let y = (TITLE + MARGIN + 10) as i32 + 24 * k as i32;
        let [r, g, b] = category_colour(*id as f64).unwrap_or([170, 170, 170]);
        root.draw(&Rectangle::new(
            [(bx, y), (bx + 16, y + 16)],
            RGBColor(r, g, b).filled(),
        ))
        .map_err(draw_err)?;
        root.draw(&Text::new(
            name.clone(),
            (bx + 22, y),
            ("sans-serif", 15).into_font().color(&BLACK),
        ))
        .map_err(draw_err)?;
    }
    Ok((TITLE + MARGIN + 10) as i32 + 24 * legend.len() as i32 + 8)
}

/// The grey of points without a value, explained under the bar or legend.
fn draw_no_value(root: &Area, (w, y): (u32, i32), count: usize) -> Result<(), PlotError> {
    let bx = (w + 2 * MARGIN + 10) as i32;
    root.draw(&Rectangle::new(
        [(bx, y), (bx + 16, y + 16)],
        RGBColor(170, 170, 170).filled(),
    ))
    .map_err(draw_err)?;
    for (k, line) in ["no value".to_string(), format!("({count} points)")]
        .into_iter()
        .enumerate()
    {
        root.draw(&Text::new(
            line,
            (bx + 22, y + 18 * k as i32),
            ("sans-serif", 14).into_font().color(&BLACK),
        ))
        .map_err(draw_err)?;
    }
    Ok(())
}

/// The colour bar with five ticks and the field's name; returns the y
/// below it (room is left there for the no-value swatch).
fn draw_colour_bar(
    root: &Area,
    (w, h): (u32, u32),
    (vlo, vhi): (f64, f64),
    options: &RenderOptions,
) -> Result<i32, PlotError> {
    let (bx, by0, by1) = (
        (w + 2 * MARGIN + 16) as i32,
        (TITLE + MARGIN + 20) as i32,
        (TITLE + MARGIN + h) as i32 - 64,
    );
    let by1 = by1.max(by0 + 20);
    for y in by0..=by1 {
        let t = (by1 - y) as f64 / (by1 - by0) as f64;
        let [r, g, b] = options.colormap.rgb(t);
        root.draw(&Rectangle::new(
            [(bx, y), (bx + 22, y + 1)],
            RGBColor(r, g, b).filled(),
        ))
        .map_err(draw_err)?;
    }
    root.draw(&Rectangle::new(
        [(bx, by0), (bx + 22, by1 + 1)],
        BLACK.stroke_width(1),
    ))
    .map_err(draw_err)?;
    for k in 0..=4 {
        let t = k as f64 / 4.0;
        let y = by1 - ((by1 - by0) as f64 * t) as i32;
        let value = vlo + t * (vhi - vlo);
        root.draw(&Text::new(
            format!("{value:.3}"),
            (bx + 28, y - 8),
            ("sans-serif", 15).into_font().color(&BLACK),
        ))
        .map_err(draw_err)?;
    }
    root.draw(&Text::new(
        options.label.clone(),
        (bx - 4, by0 - 20),
        ("sans-serif", 16).into_font().color(&BLACK),
    ))
    .map_err(draw_err)?;
    Ok(by1 + 16)
}

/// The picture with its title above and its colour bar (or legend) to the
/// right; returns the canvas and its size.
fn compose(
    image: &[u8],
    (w, h): (u32, u32),
    (range, grey): ((f64, f64), usize),
    options: &RenderOptions,
) -> Result<(Vec<u8>, u32, u32), PlotError> {
    let (cw, ch) = (w + BAR + 2 * MARGIN, h + TITLE + 2 * MARGIN);
    let mut canvas = vec![255u8; (cw * ch * 3) as usize];
    for y in 0..h {
        let src = (y * w * 3) as usize;
        let dst = (((y + TITLE + MARGIN) * cw + MARGIN) * 3) as usize;
        canvas[dst..dst + (w * 3) as usize].copy_from_slice(&image[src..src + (w * 3) as usize]);
    }
    {
        let root = BitMapBackend::with_buffer(&mut canvas, (cw, ch)).into_drawing_area();
        root.draw(&Text::new(
            options.title.clone(),
            (MARGIN as i32, 10),
            ("sans-serif", 24).into_font().color(&BLACK),
        ))
        .map_err(draw_err)?;
        let below = if options.categorical {
            draw_legend(&root, w, &options.legend)?
        } else {
            draw_colour_bar(&root, (w, h), range, options)?
        };
        if grey > 0 {
            draw_no_value(&root, (w, below), grey)?;
        }
        root.present().map_err(draw_err)?;
    }
    Ok((canvas, cw, ch))
}

/// Draws the cloud coloured by `values` (one per point; NaN drawn grey) to
/// an RGB buffer; returns (buffer, width, height, stats).
pub fn render_rgb(
    cloud: &crate::PointCloud,
    values: &[f64],
    options: &RenderOptions,
) -> Result<(Vec<u8>, u32, u32, RenderStats), PlotError> {
    register_font();
    let uv = project(cloud, options.view);
    let frame = Frame::of(&uv, options)?;
    let mut stats = RenderStats {
        range: value_range(values, options),
        ..Default::default()
    };
    let image = splat(&uv, values, &frame, options, &mut stats);
    let (canvas, cw, ch) = compose(
        &image,
        (frame.w, frame.h),
        (stats.range, stats.grey),
        options,
    )?;
    stats.width = cw;
    stats.height = ch;
    Ok((canvas, cw, ch, stats))
}

/// Encodes an RGB buffer as PNG into `out`.
pub fn encode_png(
    rgb: &[u8],
    (width, height): (u32, u32),
    (filter, compression): (png::AdaptiveFilterType, png::Compression),
    out: impl std::io::Write,
) -> std::io::Result<()> {
    let mut enc = png::Encoder::new(out, width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_adaptive_filter(filter);
    enc.set_compression(compression);
    let mut writer = enc.write_header().map_err(std::io::Error::other)?;
    writer
        .write_image_data(rgb)
        .map_err(std::io::Error::other)?;
    writer.finish().map_err(std::io::Error::other)
}

/// Renders `values` over the cloud to a PNG at `path` (written atomically).
pub fn render_png(
    path: &Path,
    cloud: &crate::PointCloud,
    values: &[f64],
    options: &RenderOptions,
) -> Result<RenderStats, crate::Error> {
    let (rgb, w, h, stats) = render_rgb(cloud, values, options)
        .map_err(|e| crate::Error::Usage(format!("{}: {e}", path.display())))?;
    // A render is photo-like and may be large: quick to write.
    let how = (png::AdaptiveFilterType::NonAdaptive, png::Compression::Fast);
    crate::io::atomic_write(path, |f| encode_png(&rgb, (w, h), how, f))?;
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jet_maps_zero_to_blue_and_one_to_red() {
        let [r, g, b] = Colormap::Jet.rgb(0.0);
        assert!(b > 120 && r == 0 && g == 0, "{r} {g} {b}");
        let [r, g, b] = Colormap::Jet.rgb(1.0);
        assert!(r > 120 && g == 0 && b == 0, "{r} {g} {b}");
        assert_eq!(Colormap::Jet.rgb(0.5)[1], 255);
        assert_eq!(Colormap::Gray.rgb(1.0), [255, 255, 255]);
    }

    /// An organized frame without an origin is drawn on its grid with its
    /// higher beams on top, whichever way its rows count.
    #[test]
    fn a_grid_panorama_puts_the_upper_beams_on_top() {
        for bottom_first in [false, true] {
            let mut c = crate::PointCloud::default();
            let (rows, cols) = (16u32, 40u32);
            let mut grid = crate::cloud::Grid {
                rows,
                cols,
                row: Vec::new(),
                col: Vec::new(),
            };
            for r in 0..rows {
                for col in 0..cols {
                    let beam = if bottom_first { r } else { rows - 1 - r };
                    let el = (beam as f64 - 8.0).to_radians();
                    let az = (col as f64 * 2.0).to_radians();
                    c.x.push(10.0 * az.cos());
                    c.y.push(10.0 * az.sin());
                    c.z.push(10.0 * el.tan());
                    grid.row.push(r);
                    grid.col.push(col);
                }
            }
            // No origin: drawn on the grid (elevation measured from (0, 0, 0)).
            c.grid = Some(grid);
            let uv = project(&c, View::Panorama);
            // The last point is in the last row: highest beam when the rows count up.
            let (first, last) = (uv[0].unwrap()[1], uv[uv.len() - 1].unwrap()[1]);
            assert_eq!(last > first, bottom_first, "{first} {last}");
        }
    }

    #[test]
    fn a_panorama_puts_a_red_wall_where_it_is() {
        // A wall ahead-left (kd 1) and ahead-right (kd 0), seen from the origin.
        let mut c = crate::PointCloud::default();
        let mut v = Vec::new();
        for a in 0..200 {
            for e in 0..50 {
                let az = (a as f64 * 0.2 - 20.0).to_radians();
                let el = (e as f64 * 0.2 - 5.0).to_radians();
                c.x.push(5.0 * az.cos());
                c.y.push(5.0 * az.sin());
                c.z.push(5.0 * el.tan());
                v.push(if az > 0.0 { 1.0 } else { 0.0 });
            }
        }
        c.origin = crate::SensorOrigin::Single([0.0; 3]);
        let (rgb, w, h, stats) = render_rgb(
            &c,
            &v,
            &RenderOptions {
                range: Some((0.0, 1.0)),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(stats.coloured, 10_000);

        let px = |x: u32, y: u32| &rgb[((y * w + x) * 3) as usize..((y * w + x) * 3 + 3) as usize];
        let mid = TITLE + MARGIN + (h - TITLE - 2 * MARGIN) / 2;
        // Left half of the picture: positive azimuth, red.
        let left = px(MARGIN + 100, mid);
        let right = px(MARGIN + 1300, mid);
        assert!(left[0] > 100 && left[2] == 0, "{left:?}");
        assert!(right[2] > 100 && right[0] == 0, "{right:?}");
    }
}
