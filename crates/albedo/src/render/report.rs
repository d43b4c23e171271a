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

/// The metrics table: the sculpture's ROC figures and the k_d errors.
fn metric_rows(metrics: &Value) -> String {
    let s = &metrics["sculpture"];
    let row = |name: &str, v: &Value| {
        format!(
            "<tr><td>{}</td><td>{}</td></tr>\n",
            escape(name),
            escape(&v.to_string())
        )
    };
    let mut rows = String::new();
    for key in [
        "auc",
        "accuracy",
        "sensitivity",
        "specificity",
        "precision",
        "f1",
        "iou",
        "tp",
        "fp",
        "tn",
        "fn",
        "region_iou",
    ] {
        rows += &row(&format!("sculpture {key}"), &s[key]);
    }
    rows += &row("paper rule accuracy", &s["paper_rule"]["accuracy"]);
    rows += &row("paper rule sensitivity", &s["paper_rule"]["sensitivity"]);
    rows += &row(
        "diffuse k_d error median (< 60°)",
        &metrics["diffuse_kd_error"]["median"],
    );
    rows += &row(
        "diffuse k_d error p90 (< 60°)",
        &metrics["diffuse_kd_error"]["p90"],
    );
    rows += &row("k_d alone AUC", &metrics["sculpture_kd_only"]["auc"]);
    rows += &row("seconds", &metrics["seconds"]);
    rows
}

/// The report page; `materials` is the number of (material, model) fits.
pub fn index_html(metrics: &Value, figures: &[Figure], materials: usize) -> String {
    let rows = metric_rows(metrics);
    let mut figs = String::new();
    for f in figures {
        figs += &format!(
            "<figure><a href=\"{0}\"><img src=\"{0}\" alt=\"{1}\"></a><figcaption>{1}</figcaption></figure>\n",
            escape(&f.file),
            escape(&f.caption)
        );
    }
    format!(
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>albedo demo</title>\n<style>\
body{{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}}\
figure{{margin:1.5em 0}}img{{max-width:100%;border:1px solid #ccc}}figcaption{{font-size:0.95em;color:#444}}\
table{{border-collapse:collapse}}td{{border:1px solid #ccc;padding:0.2em 0.6em}}</style></head><body>\n\
<h1>albedo demo: material reflectance from LiDAR intensity</h1>\n\
<p>Simulated after Tatoglu &amp; Pochiraju: Z_att calibrated on a grey target at six distances, {materials} (material, model) fits \
from scans at six angles, then the k_d map of an outdoor sculpture scene, its segments, their materials and an ROC evaluation \
against the simulator's truth. All numbers are in <a href=\"metrics.json\">metrics.json</a>.</p>\n\
<table>\n{rows}</table>\n{figs}</body></html>\n"
    )
}
