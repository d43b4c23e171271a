//! Simulator speed in rays per second.
//!
//! `cargo bench -p albedo --bench simulate`: the `sculpture` preset scanned at
//! a finer step (about 4M rays, 17 primitives), with and without the 7-ray
//! beam footprint, and a 125k-triangle mesh through its BVH.

use albedo::simulate::presets::preset;
use albedo::simulate::{
    scan, Material, Object, Receiver, Scanner, Scene, Shape, Terrestrial, TriMesh,
};
use nalgebra::{Isometry3, Translation3};
use std::time::Instant;

fn report(name: &str, rays: usize, points: usize, secs: f64) {
    println!(
        "{name:<44} {rays:>9} rays {points:>9} points {secs:>7.2} s {:>7.2} M rays/s",
        rays as f64 / secs / 1e6
    );
}

fn main() {
    if !std::env::args().any(|a| a == "--bench") {
        eprintln!("simulate bench: run with `cargo bench -p albedo --bench simulate`");
        return;
    }
    println!(
        "albedo simulate bench, {} threads",
        rayon::current_num_threads()
    );
    let mut file = preset("sculpture").expect("preset").remove(0).scene;
    if let Some(a) = file.scanner.azimuth_deg.as_mut() {
        a[2] = 0.03;
    }
    if let Some(e) = file.scanner.elevation_deg.as_mut() {
        e[2] = 0.03;
    }
    for divergence in [0.0, 0.3] {
        file.scanner.beam_divergence_mrad = divergence;
        let l = file.load().expect("scene");
        let t = Instant::now();
        let sim = scan(&l.scene, &l.scanner, &l.receiver, 1);
        report(
            &format!("sculpture, footprint {divergence} mrad"),
            l.scanner.ray_count(),
            sim.cloud.len(),
            t.elapsed().as_secs_f64(),
        );
    }
    // A UV sphere of 250 × 250 quads (125k triangles) filling the view.
    let (stacks, slices) = (250usize, 250usize);
    let mut v = Vec::new();
    for i in 0..=stacks {
        let th = std::f64::consts::PI * i as f64 / stacks as f64;
        for j in 0..slices {
            let ph = std::f64::consts::TAU * j as f64 / slices as f64;
            v.push([th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()]);
        }
    }
    let mut t = Vec::new();
    for i in 0..stacks {
        for j in 0..slices {
            let (a, b) = (
                (i * slices + j) as u32,
                (i * slices + (j + 1) % slices) as u32,
            );
            t.push([a, b, b + slices as u32]);
            t.push([a, b + slices as u32, a + slices as u32]);
        }
    }
    let mesh = TriMesh::new(v, t).expect("mesh");
    let scene = Scene {
        objects: vec![Object {
            shape: Shape::Mesh(std::sync::Arc::new(mesh)),
            pose: Isometry3::from_parts(Translation3::new(4.0, 0.0, 0.0), Default::default()),
            material: 0,
            label: 1,
        }],
        materials: vec![Material {
            name: "white foam".into(),
            model: albedo::reflectance::model_by_name("lambertian").expect("model"),
            params: vec![0.85],
            roughness_deg: 0.5,
        }],
    };
    let scanner = Scanner::Terrestrial(Terrestrial {
        pose: Isometry3::identity(),
        azimuth_deg: (-15.0, 15.0, 0.02),
        elevation_deg: (-15.0, 15.0, 0.02),
    });
    let t0 = Instant::now();
    let sim = scan(&scene, &scanner, &Receiver::default(), 1);
    report(
        "mesh, 125k triangles (BVH)",
        scanner.ray_count(),
        sim.cloud.len(),
        t0.elapsed().as_secs_f64(),
    );
}
