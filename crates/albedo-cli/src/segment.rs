//! `albedo segment`: threshold, region growing, material labelling.

use crate::cli::{SegmentArgs, SegmentMethodArg};
use crate::output::{json_number, print_stdout, read_cloud, warn};
use crate::stages::{field_f32, load_attenuation, load_signatures, parse_ids};
use albedo::cloud::names;
use albedo::io::atomic_write;
use albedo::segment::{
    label_segments, merge_and_label, region_grow, segment_adjacency, segment_table, threshold,
    train_interval, MergeLimits, RegionOptions, SegmentRow, NO_SEGMENT,
};
use albedo::{FieldData, PointCloud};
use anyhow::{bail, Context};
use serde_json::json;
use std::path::Path;

fn kd_of(cloud: &PointCloud, path: &Path) -> anyhow::Result<Vec<f32>> {
    field_f32(cloud, names::KD).with_context(|| {
        format!(
            "{}: has no kd field; run `albedo reflectance` first",
            path.display()
        )
    })
}

/// Positive flags from a truth field and ids.
fn positives(
    cloud: &PointCloud,
    path: &Path,
    truth: &str,
    ids: &[i64],
) -> anyhow::Result<Vec<bool>> {
    let Some(f) = cloud.field(truth) else {
        bail!(
            "{}: no field '{truth}' (fields: {})",
            path.display(),
            cloud.field_names().join(", ")
        );
    };
    Ok((0..f.data.len())
        .map(|i| ids.contains(&(f.data.get_f64(i) as i64)))
        .collect())
}

pub fn run(args: SegmentArgs) -> anyhow::Result<()> {
    let read = read_cloud(&args.input_file, &args.input)?;
    let mut cloud = read.cloud;
    let kd = kd_of(&cloud, &args.input_file)?;
    let mut summary = json!({
        "input": args.input_file.display().to_string(),
        "output": args.output_file.display().to_string(),
        "points": cloud.len(),
        "method": format!("{:?}", args.method).to_lowercase(),
    });
    match args.method {
        SegmentMethodArg::Threshold => {
            let (lo, hi, trained) = match (&args.train, args.lo, args.hi) {
                (Some(train), _, _) => {
                    let (Some(truth), Some(ids)) = (&args.truth, &args.positive) else {
                        bail!("--train needs --truth FIELD and --positive IDS");
                    };
                    let ids = parse_ids(ids).map_err(anyhow::Error::msg)?;
                    let t = read_cloud(train, &args.input)?.cloud;
                    let tkd = kd_of(&t, train)?;
                    let pos = positives(&t, train, truth, &ids)?;
                    let Some(iv) = train_interval(&tkd, &pos) else {
                        bail!(
                            "{}: needs points with kd both in and out of the positive set",
                            train.display()
                        );
                    };
                    (iv.lo, iv.hi, Some(iv.youden_j))
                }
                (None, Some(lo), Some(hi)) if lo <= hi => (lo, hi, None),
                (None, Some(lo), Some(hi)) => bail!("--lo {lo} is above --hi {hi}"),
                _ => bail!(
                    "threshold needs --lo and --hi, or --train FILE --truth FIELD --positive IDS"
                ),
            };
            let seg = threshold(&kd, lo, hi);
            let inside = seg.iter().filter(|&&s| s == 1).count();
            summary["lo"] = json_number(lo);
            summary["hi"] = json_number(hi);
            summary["inside"] = json!(inside);
            if let Some(j) = trained {
                summary["training_youden_j"] = json_number(j);
            }
            eprintln!(
                "{}: {inside} of {} points have kd in [{lo:.4}, {hi:.4}] (segment = 1)",
                args.input_file.display(),
                cloud.len()
            );
            cloud.set_field(names::SEGMENT, FieldData::I32(seg));
        }
        SegmentMethodArg::Region | SegmentMethodArg::Materials => {
            let have_segments =
                args.method == SegmentMethodArg::Materials && cloud.field(names::SEGMENT).is_some();
            let mut adjacency = None;
            let (mut segment, mut count) = if have_segments {
                let s: Vec<i32> = field_f32(&cloud, names::SEGMENT)
                    .unwrap_or_default()
                    .iter()
                    .map(|&v| if v.is_finite() { v as i32 } else { NO_SEGMENT })
                    .collect();
                let count = s
                    .iter()
                    .copied()
                    .max()
                    .map_or(0, |m| (m + 1).max(0) as usize);
                (s, count)
            } else {
                let normals = match (
                    field_f32(&cloud, names::NX),
                    field_f32(&cloud, names::NY),
                    field_f32(&cloud, names::NZ),
                ) {
                    (Some(a), Some(b), Some(c)) => Some((a, b, c)),
                    _ => None,
                };
                if args.normal_angle.is_some() && normals.is_none() {
                    bail!("{}: --normal-angle needs nx ny nz; run `albedo normals` or `albedo reflectance` first", args.input_file.display());
                }
                let options = RegionOptions {
                    k: args.k,
                    tolerance: args.tolerance,
                    max_normal_angle_deg: args.normal_angle,
                    min_size: args.min_size,
                    ..Default::default()
                };
                let se = field_f32(&cloud, names::KD_STDERR);
                let r = region_grow(
                    &cloud,
                    &kd,
                    se.as_deref(),
                    normals.as_ref().map(|(a, b, c)| [&a[..], &b[..], &c[..]]),
                    &options,
                );
                summary["tolerance"] = json_number(r.tolerance);
                adjacency = Some(r.adjacency.clone());
                summary["attached"] = json!(r.attached);
                eprintln!(
                    "{}: {} segments (kd tolerance {:.2} % relative{}), {} points in none, {} attached to their neighbours' segment",
                    args.input_file.display(),
                    r.count,
                    100.0 * r.tolerance,
                    if args.tolerance.is_none() { ", from the kd noise" } else { "" },
                    r.unassigned,
                    r.attached
                );
                (r.segment, r.count)
            };
            let mut material_names: Vec<Option<String>> = vec![None; count];
            if args.method == SegmentMethodArg::Materials {
                let Some(mpath) = &args.materials else {
                    bail!("--method materials needs --materials materials.toml");
                };
                let (_, signatures) = load_signatures(mpath)?;
                let (attenuation, _) = load_attenuation(args.calibration.as_deref())?;
                if cloud.intensity.is_none() {
                    bail!("{}: has no intensity channel", args.input_file.display());
                }
                let (Some(range), Some(inc)) = (
                    field_f32(&cloud, names::RANGE),
                    field_f32(&cloud, names::INCIDENCE_DEG),
                ) else {
                    bail!(
                        "{}: needs range and incidence_deg; run `albedo reflectance` first",
                        args.input_file.display()
                    );
                };
                let (y, theta) = albedo::reflectance::returns(
                    &cloud,
                    &range,
                    &inc,
                    &attenuation,
                    args.grazing_limit,
                );
                let labels = if args.no_merge {
                    label_segments(&segment, &y, &theta, count, &signatures, args.max_distance)
                } else {
                    let adjacency = adjacency
                        .take()
                        .unwrap_or_else(|| segment_adjacency(&cloud, &segment, args.k));
                    let (remap, labels) = merge_and_label(
                        &segment,
                        &y,
                        &theta,
                        count,
                        &adjacency,
                        &signatures,
                        MergeLimits {
                            max_distance: args.max_distance,
                            min_edges: 3,
                        },
                    );
                    for s in segment.iter_mut() {
                        if let Some(&new) = usize::try_from(*s).ok().and_then(|s| remap.get(s)) {
                            *s = new;
                        }
                    }
                    let merged = count - labels.material.len();
                    eprintln!("{}: {merged} segments merged into touching ones that the same material explains as well", args.input_file.display());
                    summary["merged"] = json!(merged);
                    count = labels.material.len();
                    material_names = vec![None; count];
                    labels
                };
                let id: Vec<i32> = segment
                    .iter()
                    .map(|&s| {
                        usize::try_from(s)
                            .ok()
                            .and_then(|s| labels.material.get(s).copied().flatten())
                            .map_or(-1, |m| m as i32)
                    })
                    .collect();
                let dist: Vec<f32> = segment
                    .iter()
                    .map(|&s| {
                        usize::try_from(s)
                            .ok()
                            .and_then(|s| labels.distance.get(s))
                            .map_or(f32::NAN, |d| *d as f32)
                    })
                    .collect();
                for (s, m) in material_names.iter_mut().zip(&labels.material) {
                    *s = Some(m.map_or("unknown".to_string(), |m| signatures[m].name.clone()));
                }
                for name in &args.r#match {
                    let Some(c) = signatures.iter().position(|s| &s.name == name) else {
                        bail!(
                            "--match {name}: no such material in {} ({})",
                            mpath.display(),
                            signatures
                                .iter()
                                .map(|s| s.name.clone())
                                .collect::<Vec<_>>()
                                .join(", ")
                        );
                    };
                    let score: Vec<f32> = segment
                        .iter()
                        .map(|&s| {
                            usize::try_from(s).map_or(f32::NAN, |s| labels.margin(s, c) as f32)
                        })
                        .collect();
                    cloud.set_field(
                        &format!("match_{}", name.replace(' ', "_")),
                        FieldData::F32(score),
                    );
                }
                if let Some(old) = cloud.take_field(names::MATERIAL) {
                    warn(&format!(
                        "{}: the input's own material field is kept as material_in",
                        args.input_file.display()
                    ));
                    cloud.set_field("material_in", old.data);
                }
                cloud.set_field(names::MATERIAL, FieldData::I32(id));
                cloud.set_field("material_distance", FieldData::F32(dist));
                summary["materials"] = json!(signatures
                    .iter()
                    .map(|s| s.name.clone())
                    .collect::<Vec<_>>());
            }
            let ks = field_f32(&cloud, names::KS);
            let table = segment_table(&cloud, &segment, &kd, ks.as_deref(), count);
            summary["segments"] = json!(count);
            summary["unassigned"] = json!(segment.iter().filter(|&&s| s == NO_SEGMENT).count());
            if args.method == SegmentMethodArg::Materials {
                let mut per: Vec<(String, usize)> = Vec::new();
                for (row, name) in table.iter().zip(&material_names) {
                    let name = name.clone().unwrap_or_default();
                    match per.iter_mut().find(|p| p.0 == name) {
                        Some(p) => p.1 += row.points,
                        None => per.push((name, row.points)),
                    }
                }
                per.sort_by_key(|p| std::cmp::Reverse(p.1));
                for (name, pts) in &per {
                    eprintln!("  {name}: {pts} points");
                }
                summary["points_per_material"] = json!(per
                    .iter()
                    .map(|(n, p)| json!({"material": n, "points": p}))
                    .collect::<Vec<_>>());
            }
            cloud.set_field(names::SEGMENT, FieldData::I32(segment));
            if let Some(path) = &args.segments {
                write_table(path, &table, &material_names)?;
            }
        }
    }
    crate::output::write_cloud(&args.output_file, &cloud, &args.output)?;
    if args.json {
        print_stdout(&(serde_json::to_string_pretty(&summary)? + "\n"))?;
    }
    Ok(())
}

/// The segment table as CSV (by extension) or JSON.
fn write_table(
    path: &Path,
    table: &[SegmentRow],
    material: &[Option<String>],
) -> anyhow::Result<()> {
    let json_out = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let f = |v: f64| {
        if v.is_finite() {
            format!("{v}")
        } else {
            "nan".into()
        }
    };
    let text = if json_out {
        let rows: Vec<serde_json::Value> = table
            .iter()
            .zip(material)
            .map(|(r, m)| {
                let mut v = serde_json::to_value(r).unwrap_or_default();
                if let Some(m) = m {
                    v["material"] = json!(m);
                }
                v
            })
            .collect();
        serde_json::to_string_pretty(&rows)? + "\n"
    } else {
        let mut s = String::from("segment,points,mean_kd,mean_ks,centroid_x,centroid_y,centroid_z,extent_x,extent_y,extent_z,material\n");
        for (r, m) in table.iter().zip(material) {
            s += &format!(
                "{},{},{},{},{},{},{},{},{},{},{}\n",
                r.segment,
                r.points,
                f(r.mean_kd),
                f(r.mean_ks),
                f(r.centroid[0]),
                f(r.centroid[1]),
                f(r.centroid[2]),
                f(r.extent[0]),
                f(r.extent[1]),
                f(r.extent[2]),
                m.clone().unwrap_or_else(|| "nan".into()).replace(',', ";")
            );
        }
        s
    };
    atomic_write(path, |w| std::io::Write::write_all(w, text.as_bytes()))?;
    Ok(())
}
