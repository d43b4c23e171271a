//! Summaries of a cloud's channels, as `albedo info` reports them.

use crate::cloud::PointCloud;

/// Type, range and NaN count of one channel.
#[derive(Clone, Debug, PartialEq)]
pub struct FieldSummary {
    pub name: String,
    pub type_name: String,
    /// NaN when the channel has no finite value.
    pub min: f64,
    pub max: f64,
    pub nan: usize,
}

fn summarise(name: &str, type_name: &str, n: usize, value: impl Fn(usize) -> f64) -> FieldSummary {
    let (mut min, mut max, mut nan) = (f64::INFINITY, f64::NEG_INFINITY, 0);
    for i in 0..n {
        let v = value(i);
        if v.is_nan() {
            nan += 1;
        } else {
            min = min.min(v);
            max = max.max(v);
        }
    }
    if min > max {
        (min, max) = (f64::NAN, f64::NAN);
    }
    FieldSummary {
        name: name.to_string(),
        type_name: type_name.to_string(),
        min,
        max,
        nan,
    }
}

/// One summary per channel, in [`PointCloud::field_names`] order. Intensity
/// is reported normalised to [0, 1] (its source type in brackets).
pub fn summarise_fields(cloud: &PointCloud) -> Vec<FieldSummary> {
    let n = cloud.len();
    let mut out = vec![
        summarise("x", "f64", n, |i| cloud.x[i]),
        summarise("y", "f64", n, |i| cloud.y[i]),
        summarise("z", "f64", n, |i| cloud.z[i]),
    ];
    if let Some(c) = &cloud.intensity {
        out.push(summarise(&c.source_name, "f32", n, |i| c.values[i] as f64));
    }
    if let Some(c) = &cloud.rgb {
        let t = if c.bits > 8 { "u16" } else { "u8" };
        out.push(summarise("red", t, n, |i| c.r[i] as f64));
        out.push(summarise("green", t, n, |i| c.g[i] as f64));
        out.push(summarise("blue", t, n, |i| c.b[i] as f64));
    }
    if let Some(g) = &cloud.grid {
        let (row, column) = crate::cloud::grid_field_names(cloud);
        out.push(summarise(row, "u32", n, |i| g.row[i] as f64));
        out.push(summarise(column, "u32", n, |i| g.col[i] as f64));
    }
    for f in &cloud.fields {
        out.push(summarise(&f.name, f.data.scalar_type().name(), n, |i| {
            f.data.get_f64(i)
        }));
    }
    out
}
