//! The demo's report page: a table of its metrics and its figures with
//! captions, as one HTML file beside the pictures.

use serde_json::Value;

/// A figure of the report: file name (relative to the report) and caption.
#[derive(Clone, Debug)]
pub struct Figure {
    pub file: String,
    pub caption: String,
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// A number as the table shows it: a share as a percentage, a score with
/// four decimals at most, a count as it is; "–" when missing.
fn shown(v: &Value, unit: Unit) -> String {
    let Some(x) = v.as_f64() else {
        return "–".into();
    };
    match unit {
        Unit::Percent => format!("{:.2} %", 100.0 * x),
        Unit::Score => format!("{x:.4}"),
        Unit::Count => format!("{x:.0}"),
        Unit::Seconds => format!("{x:.1} s"),
    }
}

#[derive(Clone, Copy)]
enum Unit {
    Percent,
    Score,
    Count,
    Seconds,
}

/// The metrics table: measure, value, and the paper's figure or the
/// target beside it.
fn metric_rows(metrics: &Value) -> String {
    let s = &metrics["sculpture"];
    let e = &metrics["diffuse_kd_error"];
    let rows: [(&str, &Value, Unit, &str); 15] = [
        (
            "sculpture: AUC of the bronze margin",
            &s["auc"],
            Unit::Score,
            "",
        ),
        (
            "accuracy at Youden's J",
            &s["accuracy"],
            Unit::Percent,
            "target ≥ 95 %",
        ),
        (
            "sensitivity at Youden's J",
            &s["sensitivity"],
            Unit::Percent,
            "target ≥ 95 %",
        ),
        (
            "specificity at Youden's J",
            &s["specificity"],
            Unit::Percent,
            "",
        ),
        (
            "precision at Youden's J",
            &s["precision"],
            Unit::Percent,
            "",
        ),
        ("IoU at Youden's J", &s["iou"], Unit::Score, ""),
        (
            "accuracy at the paper's rule",
            &s["paper_rule"]["accuracy"],
            Unit::Percent,
            "paper: 69.8 %",
        ),
        (
            "sensitivity at the paper's rule",
            &s["paper_rule"]["sensitivity"],
            Unit::Percent,
            "paper: 94.6 %",
        ),
        (
            "best single region's IoU with the sculpture",
            &s["region_iou"],
            Unit::Score,
            "target ≥ 0.9",
        ),
        ("segments after merging", &s["segments"], Unit::Count, ""),
        (
            "k_d alone: AUC",
            &metrics["sculpture_kd_only"]["auc"],
            Unit::Score,
            "",
        ),
        (
            "diffuse surfaces below 60°: median |k_d error|",
            &e["median"],
            Unit::Percent,
            "target ≤ 2 %",
        ),
        (
            "diffuse surfaces below 60°: 90th percentile",
            &e["p90"],
            Unit::Percent,
            "target ≤ 6 %",
        ),
        (
            "points on diffuse surfaces below 60°",
            &e["points"],
            Unit::Count,
            "",
        ),
        ("run time", &metrics["seconds"], Unit::Seconds, ""),
    ];
    let mut out = String::from("<tr><th>measure</th><th>value</th><th>paper / target</th></tr>\n");
    for (name, v, unit, beside) in rows {
        out += &format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            escape(name),
            escape(&shown(v, unit)),
            escape(beside)
        );
    }
    out
}

/// The report page; `materials` is the number of (material, model) fits.
pub fn index_html(
    metrics: &Value,
    figures: &[Figure],
    views: &[Figure],
    materials: usize,
) -> String {
    let rows = metric_rows(metrics);
    let mut figs: String = views
        .iter()
        .map(|v| {
            format!(
                "<figure class=\"view\"><iframe src=\"{0}\" title=\"{1}\"></iframe><figcaption>{1} <a href=\"{0}\">Open it on its own page.</a></figcaption></figure>\n",
                escape(&v.file),
                escape(&v.caption)
            )
        })
        .collect();
    for (k, f) in figures.iter().enumerate() {
        figs += &format!(
            "<figure id=\"fig{n}\"><a href=\"{0}\"><img src=\"{0}\" alt=\"{1}\"></a><figcaption><b>Figure {n}.</b> {1}</figcaption></figure>\n",
            escape(&f.file),
            escape(&f.caption),
            n = k + 1
        );
    }
    format!(
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>albedo demo</title>\n<style>\
body{{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}}\
figure{{margin:1.5em 0}}img{{max-width:100%;border:1px solid #ccc}}iframe{{width:100%;height:640px;border:1px solid #ccc}}figcaption{{font-size:0.95em;color:#444}}\
table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:0.2em 0.6em;text-align:left}}</style></head><body>\n\
<h1>albedo demo: material reflectance from LiDAR intensity</h1>\n\
<p>Simulated after Tatoglu &amp; Pochiraju: Z_att calibrated on a grey target at six distances, {materials} (material, model) fits \
from scans at six angles, then the k_d map of an outdoor sculpture scene, its segments, their materials and an ROC evaluation \
against the simulator's truth. All numbers are in <a href=\"metrics.json\">metrics.json</a>.</p>\n\
<table>\n{rows}</table>\n{figs}</body></html>\n"
    )
}
