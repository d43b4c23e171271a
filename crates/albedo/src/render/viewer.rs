//! `albedo view`: one self-contained HTML page with an interactive WebGL
//! view of a cloud (three.js, embedded with its licence; nothing is fetched
//! when the page is opened). The page gets the points relative to their
//! centre as f32, and each field as 16-bit codes (exact for integer fields
//! whose span fits, quantised over the field's range otherwise, 65535 for
//! a missing value), base64 in `<script>` blocks; the colour map, each
//! field's colour range and its ids come precomputed.

use crate::cloud::PointCloud;
use base64::Engine;
use serde::Serialize;

/// Where the page's code comes from: the three.js build that build.rs
/// fetched (None when this build has no viewer).
#[cfg(albedo_viewer)]
const THREE: Option<[&str; 3]> = Some([
    include_str!(concat!(env!("OUT_DIR"), "/three.module.min.js")),
    include_str!(concat!(env!("OUT_DIR"), "/OrbitControls.js")),
    include_str!(concat!(env!("OUT_DIR"), "/three-LICENSE")),
]);
#[cfg(not(albedo_viewer))]
const THREE: Option<[&str; 3]> = None;

const TEMPLATE: &str = include_str!("../../viewer/viewer.html");
const SCRIPT: &str = include_str!("../../viewer/viewer.js");

/// The code a missing value gets.
const MISSING: u16 = u16::MAX;

#[derive(Clone, Debug)]
pub struct ViewerOptions {
    pub title: String,
    /// The field coloured first.
    pub field: String,
    /// Fields drawn with one distinct colour per id.
    pub id_fields: Vec<String>,
}

/// How one field is coded and coloured.
#[derive(Clone, Debug, Serialize)]
struct FieldMeta {
    name: String,
    /// "ids" (a colour per id, with a legend) or "values" (the colour map).
    kind: &'static str,
    /// value = offset + code × scale.
    offset: f64,
    scale: f64,
    /// Codes are the values themselves (integers whose span fits).
    exact: bool,
    /// Colour range: the 2nd and 98th percentiles (values).
    lo: f64,
    hi: f64,
    min: f64,
    max: f64,
    missing: usize,
    /// Ids: (id, points) by count, at most 24.
    ids: Vec<(i64, usize)>,
}

#[derive(Clone, Debug, Serialize)]
struct Meta {
    title: String,
    points: usize,
    centre: [f64; 3],
    /// The sensor, relative to the centre (one origin only).
    origin: Option<[f64; 3]>,
    field: String,
    fields: Vec<FieldMeta>,
    /// The colour map (turbo), 256 entries.
    colormap: Vec<[u8; 3]>,
    /// The categorical palette, cycled over ids.
    palette: Vec<[u8; 3]>,
}

/// Why no page could be made.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    #[error("this albedo was built without the viewer: three.js could not be fetched from the npm registry at build time (rebuild with Node.js and npm on the PATH, or ALBEDO_THREE_DIR naming an unpacked three@0.170.0)")]
    NotBuilt,
    #[error("has no points to view")]
    Empty,
}

/// A page and the fields it offers.
pub struct ViewerPage {
    pub html: String,
    pub fields: Vec<String>,
}

/// The page for `cloud` (already subsampled as wanted).
pub fn viewer_html(cloud: &PointCloud, options: &ViewerOptions) -> Result<ViewerPage, ViewerError> {
    let [three, orbit, licence] = THREE.ok_or(ViewerError::NotBuilt)?;
    let n = cloud.len();
    if n == 0 {
        return Err(ViewerError::Empty);
    }
    let centre = centre_of(cloud);
    let mut blobs = vec![positions(cloud, centre)];
    let mut fields = Vec::new();
    for (name, values) in fields_of(cloud) {
        let ids = options.id_fields.contains(&name);
        let (meta, codes) = coded(&name, &values, ids);
        fields.push(meta);
        blobs.push(codes.iter().flat_map(|c| c.to_le_bytes()).collect());
    }
    let field = if fields.iter().any(|f| f.name == options.field) {
        options.field.clone()
    } else {
        fields.first().map_or_else(String::new, |f| f.name.clone())
    };
    let meta = Meta {
        title: options.title.clone(),
        points: n,
        centre,
        origin: match &cloud.origin {
            crate::cloud::SensorOrigin::Single(o) => Some([0, 1, 2].map(|k| o[k] - centre[k])),
            _ => None,
        },
        field,
        fields,
        colormap: (0..256)
            .map(|k| super::image::Colormap::Turbo.rgb(k as f64 / 255.0))
            .collect(),
        palette: (0..19)
            .filter_map(|k| super::image::category_colour(k as f64))
            .collect(),
    };
    Ok(ViewerPage {
        html: page(&meta, &blobs, [three, orbit, licence]),
        fields: meta.fields.iter().map(|f| f.name.clone()).collect(),
    })
}

/// Fills the template. Script text is kept from closing its `<script>`
/// block early (`</` never appears in JSON or base64, and three.js has none).
fn page(meta: &Meta, blobs: &[Vec<u8>], [three, orbit, licence]: [&str; 3]) -> String {
    let b64 = base64::engine::general_purpose::STANDARD;
    let data: String = blobs
        .iter()
        .enumerate()
        .map(|(k, b)| {
            format!(
                "<script type=\"application/octet-stream\" id=\"albedo-blob-{k}\">{}</script>\n",
                b64.encode(b)
            )
        })
        .collect();
    let json = serde_json::to_string(meta)
        .unwrap_or_default()
        .replace("</", "<\\/");
    fill(
        TEMPLATE,
        &[
            ("{{TITLE}}", &html_escape(&meta.title)),
            ("{{LICENSE}}", &html_escape(licence)),
            ("{{META}}", &json),
            ("{{BLOBS}}", &data),
            ("{{THREE}}", &three.replace("</script", "<\\/script")),
            ("{{ORBIT}}", &orbit.replace("</script", "<\\/script")),
            ("{{SCRIPT}}", SCRIPT),
        ],
    )
}

/// The template with each placeholder replaced, in one pass (a value that
/// happens to contain a placeholder's name is left as it is).
fn fill(template: &str, values: &[(&str, &str)]) -> String {
    let mut out =
        String::with_capacity(template.len() + values.iter().map(|v| v.1.len()).sum::<usize>());
    let mut rest = template;
    while let Some((at, key, value)) = values
        .iter()
        .filter_map(|(k, v)| rest.find(k).map(|at| (at, *k, *v)))
        .min_by_key(|m| m.0)
    {
        out.push_str(&rest[..at]);
        out.push_str(value);
        rest = &rest[at + key.len()..];
    }
    out.push_str(rest);
    out
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The middle of the bounding box: positions relative to it keep f32's
/// precision on georeferenced coordinates.
fn centre_of(cloud: &PointCloud) -> [f64; 3] {
    cloud.bounds().map_or([0.0; 3], |(lo, hi)| {
        [0, 1, 2].map(|k| ((lo[k] + hi[k]) / 2.0).round())
    })
}

fn positions(cloud: &PointCloud, c: [f64; 3]) -> Vec<u8> {
    let mut out = Vec::with_capacity(cloud.len() * 12);
    for i in 0..cloud.len() {
        for v in [cloud.x[i] - c[0], cloud.y[i] - c[1], cloud.z[i] - c[2]] {
            let v = if v.is_finite() { v as f32 } else { 0.0 };
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// Every field to show: intensity (in its normalised units), then the
/// cloud's fields in order.
fn fields_of(cloud: &PointCloud) -> Vec<(String, Vec<f64>)> {
    let mut out = Vec::new();
    if let Some(i) = &cloud.intensity {
        out.push((
            "intensity".to_string(),
            i.values.iter().map(|&v| v as f64).collect(),
        ));
    }
    for f in &cloud.fields {
        if f.name == "intensity" {
            continue;
        }
        out.push((
            f.name.clone(),
            (0..f.data.len()).map(|i| f.data.get_f64(i)).collect(),
        ));
    }
    out
}

/// A field's codes and how to read them.
fn coded(name: &str, values: &[f64], ids: bool) -> (FieldMeta, Vec<u16>) {
    let mut finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    finite.sort_by(f64::total_cmp);
    let pct = |q: f64| {
        finite
            .get(((finite.len().max(1) - 1) as f64 * q).round() as usize)
            .copied()
            .unwrap_or(0.0)
    };
    let (min, max) = (pct(0.0), pct(1.0));
    let integers = finite.iter().all(|v| v.fract() == 0.0);
    let exact = integers && max - min < MISSING as f64;
    let scale = if exact {
        1.0
    } else {
        ((max - min) / (MISSING - 1) as f64).max(f64::MIN_POSITIVE)
    };
    let codes = values
        .iter()
        .map(|&v| {
            if v.is_finite() {
                ((v - min) / scale).round().clamp(0.0, (MISSING - 1) as f64) as u16
            } else {
                MISSING
            }
        })
        .collect();
    let meta = FieldMeta {
        name: name.to_string(),
        kind: if ids { "ids" } else { "values" },
        offset: min,
        scale,
        exact,
        lo: pct(0.02),
        hi: pct(0.98).max(pct(0.02) + scale),
        min,
        max,
        missing: values.len() - finite.len(),
        ids: if ids { top_ids(&finite) } else { Vec::new() },
    };
    (meta, codes)
}

/// The most frequent ids of sorted values, at most 24.
fn top_ids(sorted: &[f64]) -> Vec<(i64, usize)> {
    let mut counts: Vec<(i64, usize)> = sorted
        .chunk_by(|a, b| a == b)
        .map(|run| (run[0] as i64, run.len()))
        .collect();
    counts.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    counts.truncate(24);
    counts
}

/// At most `max_points` point indices, one per cell of the coarsest grid
/// that keeps the count under the limit (the first point of each cell in
/// input order): a spatial subsample that thins dense parts first.
pub fn spatial_subsample(cloud: &PointCloud, max_points: usize) -> Vec<usize> {
    let n = cloud.len();
    let all: Vec<usize> = (0..n).filter(|&i| cloud.is_finite(i)).collect();
    if all.len() <= max_points.max(1) {
        return all;
    }
    let Some((lo, hi)) = cloud.bounds() else {
        return Vec::new();
    };
    let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0.0f64, f64::max);
    // Grow the cell until the count fits, then bisect between the last
    // cell that kept too many and the first that fits, to come close to
    // the limit (a regular scan pattern makes the count jump with the cell).
    let mut small = (extent / (max_points as f64).sqrt() / 8.0).max(1e-6);
    let mut big = small * 1.5;
    let mut best = one_per_cell(cloud, &all, lo, big);
    while best.len() > max_points {
        small = big;
        big *= 1.5;
        best = one_per_cell(cloud, &all, lo, big);
    }
    for _ in 0..8 {
        let mid = (small * big).sqrt();
        let kept = one_per_cell(cloud, &all, lo, mid);
        if kept.len() <= max_points {
            big = mid;
            best = kept;
        } else {
            small = mid;
        }
    }
    best
}

fn one_per_cell(cloud: &PointCloud, points: &[usize], lo: [f64; 3], cell: f64) -> Vec<usize> {
    let key = |i: usize| {
        [cloud.x[i] - lo[0], cloud.y[i] - lo[1], cloud.z[i] - lo[2]].map(|v| (v / cell) as i64)
    };
    let mut seen = std::collections::HashSet::with_capacity(points.len() / 4);
    points
        .iter()
        .copied()
        .filter(|&i| seen.insert(key(i)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_exact_for_ids_and_close_for_values() {
        let ids = [3.0, 7.0, f64::NAN, 3.0];
        let (m, c) = coded("segment", &ids, true);
        assert!(m.exact);
        assert_eq!(c, vec![0, 4, MISSING, 0]);
        assert_eq!(m.ids, vec![(3, 2), (7, 1)]);
        assert_eq!(m.missing, 1);
        let v: Vec<f64> = (0..1000).map(|i| 0.1 + i as f64 * 1e-3).collect();
        let (m, c) = coded("kd", &v, false);
        for (x, &k) in v.iter().zip(&c) {
            assert!((m.offset + k as f64 * m.scale - x).abs() <= m.scale);
        }
    }

    #[test]
    fn subsample_keeps_the_limit_and_spreads_over_space() {
        let mut cloud = PointCloud::default();
        for i in 0..20_000 {
            // A dense corner and a sparse rest.
            let (x, y) = if i < 15_000 {
                ((i % 100) as f64 * 0.001, (i / 100) as f64 * 0.001)
            } else {
                ((i % 50) as f64 * 0.2, ((i - 15_000) / 50) as f64 * 0.2)
            };
            cloud.x.push(x);
            cloud.y.push(y);
            cloud.z.push(0.0);
        }
        let kept = spatial_subsample(&cloud, 2_000);
        assert!(kept.len() <= 2_000 && kept.len() > 500, "{}", kept.len());
        let sparse = kept.iter().filter(|&&i| i >= 15_000).count();
        assert!(
            sparse * 2 > kept.len(),
            "sparse part kept: {sparse} of {}",
            kept.len()
        );
        assert_eq!(spatial_subsample(&cloud, 50_000).len(), 20_000);
    }
}
