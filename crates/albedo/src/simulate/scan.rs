//! Casting a scanner's rays into a scene and reporting what it would see.

use super::scanner::{Quantisation, Receiver, Scanner};
use super::shapes::Shape;
use crate::cloud::{names, FieldData, Grid, Intensity, PointCloud, SensorOrigin};
use crate::reflectance::ReflectanceModel;
use nalgebra::{Isometry3, Point3, Vector3};
use rayon::prelude::*;

/// A named material: a reflectance model with its parameters, and surface
/// roughness as the σ (degrees) of the micro-normal's tilt.
#[derive(Clone)]
pub struct Material {
    pub name: String,
    pub model: &'static dyn ReflectanceModel,
    pub params: Vec<f64>,
    pub roughness_deg: f64,
}

impl std::fmt::Debug for Material {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Material")
            .field("name", &self.name)
            .field("model", &self.model.name())
            .field("params", &self.params)
            .field("roughness_deg", &self.roughness_deg)
            .finish()
    }
}

impl Material {
    /// k_d: the first parameter of every model.
    pub fn kd(&self) -> f64 {
        self.params.first().copied().unwrap_or(0.0)
    }

    /// k_s (k_BP for Blinn–Phong): the second parameter when the model has a
    /// specular term, else 0.
    pub fn ks(&self) -> f64 {
        match self.model.parameter_names().get(1) {
            Some(&"ks") => self.params[1],
            _ => 0.0,
        }
    }
}

/// A primitive placed in the scene, with its material and object id.
#[derive(Clone, Debug)]
pub struct Object {
    pub shape: Shape,
    pub pose: Isometry3<f64>,
    /// Index into the scene's materials.
    pub material: usize,
    /// The object id written as `label`.
    pub label: u32,
}

#[derive(Clone, Debug, Default)]
pub struct Scene {
    pub objects: Vec<Object>,
    pub materials: Vec<Material>,
}

/// Truth field names beyond the contract ones (`label`, `material`).
pub mod truth {
    pub const KD_TRUE: &str = "kd_true";
    pub const KS_TRUE: &str = "ks_true";
    pub const NX_TRUE: &str = "nx_true";
    pub const NY_TRUE: &str = "ny_true";
    pub const NZ_TRUE: &str = "nz_true";
    pub const INCIDENCE_TRUE_DEG: &str = "incidence_true_deg";
    pub const RANGE_TRUE: &str = "range_true";
}

/// One return.
#[derive(Clone, Copy)]
struct Sample {
    row: u32,
    col: u32,
    ring: u16,
    position: [f64; 3],
    intensity: f64,
    label: u32,
    material: u16,
    normal: [f32; 3],
    incidence_deg: f32,
    range: f32,
}

/// A counter-based random stream: the same (seed, ray) gives the same
/// numbers on any thread, so a scan is identical for a seed, byte for byte.
struct RayRng(u64);

impl RayRng {
    fn new(seed: u64, ray: u64) -> RayRng {
        RayRng(seed ^ ray.wrapping_mul(0x9E37_79B9_7F4A_7C15))
    }

    /// splitmix64.
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn gaussian(&mut self) -> f64 {
        let (u, v) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// The nearest hit among all objects: (t, normal, object index).
fn cast(
    scene: &Scene,
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
    max_t: f64,
) -> Option<(f64, Vector3<f64>, usize)> {
    let mut best: Option<(f64, Vector3<f64>, usize)> = None;
    for (k, o) in scene.objects.iter().enumerate() {
        let limit = best.map_or(max_t, |b| b.0);
        if let Some(h) = o.shape.cast(&o.pose, origin, dir, limit) {
            best = Some((h.t, h.normal, k));
        }
    }
    best
}

/// Tilts `n` by a random angle of σ `sigma_rad` in a random direction.
fn jitter(n: &Vector3<f64>, sigma_rad: f64, rng: &mut RayRng) -> Vector3<f64> {
    if sigma_rad <= 0.0 {
        return *n;
    }
    let (u, v) = crate::geometry::tangent_basis(n);
    let (a, b) = (rng.gaussian() * sigma_rad, rng.gaussian() * sigma_rad);
    (n + u * a.tan() + v * b.tan()).normalize()
}

/// The result of a simulated scan: an ordinary cloud with truth fields, and
/// the material names indexed by the `material` field.
#[derive(Clone, Debug)]
pub struct Simulated {
    pub cloud: PointCloud,
    pub materials: Vec<String>,
}

/// Scans `scene`. Intensity is `Z_att(r) · model(θ_micro)` (eq. 1),
/// θ_micro the angle between the ray and the jittered micro-normal, then
/// noise, clamping to [0, 1] and quantisation. Misses, returns beyond the
/// maximum range and dropouts give no point; the grid keeps every return's
/// row and column, and multi-beam scanners add `ring`.
pub fn scan(scene: &Scene, scanner: &Scanner, receiver: &Receiver, seed: u64) -> Simulated {
    const CHUNK: usize = 4096;
    let (rows, cols) = scanner.grid();
    let n = scanner.ray_count();
    let origin = Point3::from(scanner.pose().translation.vector);
    let per_chunk: Vec<Vec<Sample>> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut out = Vec::new();
            for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                if let Some(s) = trace(scene, scanner, receiver, seed, origin, i) {
                    out.push(s);
                }
            }
            out
        })
        .collect();
    let samples: Vec<Sample> = per_chunk.into_iter().flatten().collect();
    let mut cloud = to_cloud(
        &samples,
        scene,
        receiver.quantisation,
        [origin.x, origin.y, origin.z],
        rows,
        cols,
    );
    if matches!(scanner, Scanner::Spinning(_)) {
        cloud.set_field(
            names::RING,
            FieldData::U16(samples.iter().map(|s| s.ring).collect()),
        );
    }
    Simulated {
        cloud,
        materials: scene.materials.iter().map(|m| m.name.clone()).collect(),
    }
}

/// One sub-ray's hit: distance, normal, object, and the reflected
/// intensity before receiver noise.
fn sub_ray(
    scene: &Scene,
    receiver: &Receiver,
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
    rng: &mut RayRng,
) -> Option<(f64, Vector3<f64>, usize, f64)> {
    let (t, normal, k) = cast(scene, origin, dir, receiver.max_range_m)?;
    let material = scene.materials.get(scene.objects[k].material)?;
    let micro = jitter(&normal, material.roughness_deg.to_radians(), rng);
    let micro_incidence = (-micro.dot(dir)).clamp(0.0, 1.0).acos();
    let r = receiver.attenuation.evaluate(t)
        * material.model.evaluate(&material.params, micro_incidence);
    Some((t, normal, k, r))
}

/// Directions sampling a beam of full divergence `mrad` around `dir`: the
/// centre and six on the ring at half the divergence.
fn footprint(dir: &Vector3<f64>, mrad: f64) -> [Vector3<f64>; 7] {
    let half = mrad * 1e-3 / 2.0;
    let (u, v) = crate::geometry::tangent_basis(dir);
    let mut out = [*dir; 7];
    for (k, o) in out.iter_mut().enumerate().skip(1) {
        let a = (k - 1) as f64 * std::f64::consts::TAU / 6.0;
        *o = (dir + (u * a.cos() + v * a.sin()) * half.tan()).normalize();
    }
    out
}

/// The return of ray `i`, if any.
fn trace(
    scene: &Scene,
    scanner: &Scanner,
    receiver: &Receiver,
    seed: u64,
    origin: Point3<f64>,
    i: usize,
) -> Option<Sample> {
    let ray = scanner.ray(i);
    let mut rng = RayRng::new(seed, i as u64);
    let dir = ray.direction;
    let (t, normal, k, mut r) = if receiver.beam_divergence_mrad > 0.0 {
        // The footprint's mean return; the geometry of the first sub-ray that hits.
        let mut first = None;
        let mut sum = 0.0;
        for d in footprint(&dir, receiver.beam_divergence_mrad) {
            if let Some((t, n, k, r)) = sub_ray(scene, receiver, &origin, &d, &mut rng) {
                sum += r;
                first.get_or_insert((t, n, k));
            }
        }
        let (t, n, k) = first?;
        (t, n, k, sum / 7.0)
    } else {
        sub_ray(scene, receiver, &origin, &dir, &mut rng)?
    };
    if receiver.dropout > 0.0 && rng.uniform() < receiver.dropout {
        return None;
    }
    let object = &scene.objects[k];
    let incidence = (-normal.dot(&dir)).clamp(-1.0, 1.0).acos();
    if receiver.intensity_noise > 0.0 {
        r *= 1.0 + receiver.intensity_noise * rng.gaussian();
    }
    let measured_t = t + receiver.range_noise_m * rng.gaussian();
    let p = origin + dir * measured_t;
    Some(Sample {
        row: ray.row,
        col: ray.col,
        ring: ray.ring.unwrap_or(0),
        position: [p.x, p.y, p.z],
        intensity: r.clamp(0.0, 1.0),
        label: object.label,
        material: object.material as u16,
        normal: [normal.x as f32, normal.y as f32, normal.z as f32],
        incidence_deg: incidence.to_degrees() as f32,
        range: t as f32,
    })
}

fn to_cloud(
    samples: &[Sample],
    scene: &Scene,
    q: Quantisation,
    origin: [f64; 3],
    rows: usize,
    cols: usize,
) -> PointCloud {
    let mut c = PointCloud {
        x: samples.iter().map(|s| s.position[0]).collect(),
        y: samples.iter().map(|s| s.position[1]).collect(),
        z: samples.iter().map(|s| s.position[2]).collect(),
        origin: SensorOrigin::Single(origin),
        ..Default::default()
    };
    let raw = match q {
        Quantisation::Bits8 => FieldData::U8(
            samples
                .iter()
                .map(|s| (s.intensity * 255.0).round() as u8)
                .collect(),
        ),
        Quantisation::Bits16 => FieldData::U16(
            samples
                .iter()
                .map(|s| (s.intensity * 65535.0).round() as u16)
                .collect(),
        ),
        Quantisation::Float => FieldData::F32(samples.iter().map(|s| s.intensity as f32).collect()),
    };
    let mut intensity = Intensity::from_raw(names::INTENSITY, &raw);
    if q == Quantisation::Bits16 {
        // A 16-bit receiver's full scale is 65535 even if this scan is dim.
        intensity = Intensity {
            full_scale: 65535.0,
            kind: crate::cloud::IntensityKind::U16,
            values: samples
                .iter()
                .map(|s| ((s.intensity * 65535.0).round() / 65535.0) as f32)
                .collect(),
            ..intensity
        };
    }
    c.intensity = Some(intensity);
    c.grid = Some(Grid {
        rows: rows as u32,
        cols: cols as u32,
        row: samples.iter().map(|s| s.row).collect(),
        col: samples.iter().map(|s| s.col).collect(),
    });
    let kd: Vec<f32> = samples
        .iter()
        .map(|s| scene.materials[s.material as usize].kd() as f32)
        .collect();
    let ks: Vec<f32> = samples
        .iter()
        .map(|s| scene.materials[s.material as usize].ks() as f32)
        .collect();
    let fields: [(&str, FieldData); 9] = [
        (
            names::LABEL,
            FieldData::U32(samples.iter().map(|s| s.label).collect()),
        ),
        (
            names::MATERIAL,
            FieldData::U16(samples.iter().map(|s| s.material).collect()),
        ),
        (truth::KD_TRUE, FieldData::F32(kd)),
        (truth::KS_TRUE, FieldData::F32(ks)),
        (
            truth::NX_TRUE,
            FieldData::F32(samples.iter().map(|s| s.normal[0]).collect()),
        ),
        (
            truth::NY_TRUE,
            FieldData::F32(samples.iter().map(|s| s.normal[1]).collect()),
        ),
        (
            truth::NZ_TRUE,
            FieldData::F32(samples.iter().map(|s| s.normal[2]).collect()),
        ),
        (
            truth::INCIDENCE_TRUE_DEG,
            FieldData::F32(samples.iter().map(|s| s.incidence_deg).collect()),
        ),
        (
            truth::RANGE_TRUE,
            FieldData::F32(samples.iter().map(|s| s.range).collect()),
        ),
    ];
    for (name, data) in fields {
        c.set_field(name, data);
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reflectance::{model_by_name, Attenuation};
    use crate::simulate::{LineScanner, Spinning, Terrestrial};
    use nalgebra::{Translation3, UnitQuaternion};

    fn wall(kd: f64, distance: f64) -> Scene {
        // A 2 m square facing the scanner (normal −x) at `distance` along +x.
        let rot = UnitQuaternion::rotation_between(&Vector3::z(), &-Vector3::x()).unwrap();
        Scene {
            objects: vec![Object {
                shape: Shape::Plane {
                    half_extents: Some([1.0, 1.0]),
                },
                pose: Isometry3::from_parts(Translation3::new(distance, 0.0, 0.0), rot),
                material: 0,
                label: 7,
            }],
            materials: vec![Material {
                name: "grey".into(),
                model: model_by_name("lambertian").unwrap(),
                params: vec![kd],
                roughness_deg: 0.0,
            }],
        }
    }

    fn scanner(step: f64) -> Scanner {
        Scanner::Terrestrial(Terrestrial {
            pose: Isometry3::identity(),
            azimuth_deg: (-5.0, 5.0, step),
            elevation_deg: (-5.0, 5.0, step),
        })
    }

    #[test]
    fn spinning_scanner_records_rings_firing_by_firing() {
        // A 16-beam sensor inside a 10 m sphere: every ray hits.
        let mut scene = wall(0.5, 4.0);
        scene.objects[0].shape = Shape::Sphere { radius: 10.0 };
        scene.objects[0].pose = Isometry3::identity();
        let s = Scanner::Spinning(Spinning::even(Isometry3::identity(), 16, 2.0, -24.8, 1.0));
        let sim = scan(&scene, &s, &Receiver::default(), 3);
        let c = &sim.cloud;
        assert_eq!(c.len(), 16 * 360);
        let ring = &c.field("ring").unwrap().data;
        assert_eq!(
            (ring.get_f64(0), ring.get_f64(15), ring.get_f64(16)),
            (0.0, 15.0, 0.0)
        );
        // Beam 15 looks 24.8° down.
        let el = (c.z[15] / 10.0).asin().to_degrees();
        assert!((el + 24.8).abs() < 1e-6, "{el}");
        assert_eq!(c.grid.as_ref().map(|g| (g.rows, g.cols)), Some((16, 360)));
    }

    #[test]
    fn a_footprint_half_off_the_edge_returns_about_half() {
        let receiver = Receiver {
            beam_divergence_mrad: 20.0,
            ..Default::default()
        };
        // A wall edge at y = 1 seen from 4 m: aim straight at the edge.
        let scene = wall(0.6, 4.0);
        let edge_az = (1.0f64 / 4.0).atan().to_degrees();
        let s = Scanner::Terrestrial(Terrestrial {
            pose: Isometry3::identity(),
            azimuth_deg: (0.0, edge_az, edge_az),
            elevation_deg: (0.0, 0.0, 1.0),
        });
        let sim = scan(&scene, &s, &receiver, 1);
        let i = sim.cloud.intensity.as_ref().unwrap();
        assert_eq!(sim.cloud.len(), 2);
        // Centre of the wall: the whole footprint hits (cos of 10 mrad ≈ 1).
        assert!((i.values[0] as f64 - 0.6).abs() < 1e-3, "{}", i.values[0]);
        // On the edge only part of the footprint hits (between 2 and 6 of 7
        // sub-rays, and the edge ray meets the wall at 14°).
        let ratio = i.values[1] as f64 / i.values[0] as f64;
        assert!((1.5 / 7.0..6.5 / 7.0).contains(&ratio), "{ratio}");
    }

    #[test]
    fn line_scanner_records_profile_by_profile() {
        let s = Scanner::Line(LineScanner {
            pose: Isometry3::identity(),
            fan_deg: (-5.0, 5.0, 1.0),
            pan_deg: (-5.0, 5.0, 1.0),
        });
        let sim = scan(&wall(0.5, 4.0), &s, &Receiver::default(), 3);
        let g = sim.cloud.grid.as_ref().unwrap();
        // The first profile (column 0) comes first, all 11 fan angles.
        assert!((0..11).all(|i| g.col[i] == 0));
        assert_eq!(g.col[11], 1);
    }

    #[test]
    fn lambertian_plane_at_normal_incidence_returns_kd_times_zatt() {
        let att = Attenuation::InverseSquare { a: 16.0, near: 0.0 };
        let receiver = Receiver {
            attenuation: att.clone(),
            ..Default::default()
        };
        // The central ray (row 5, col 5 of an 11 × 11 grid at 1°) is normal to the wall.
        let sim = scan(&wall(0.6, 4.0), &scanner(1.0), &receiver, 1);
        let c = &sim.cloud;
        let g = c.grid.as_ref().unwrap();
        let centre = (0..c.len())
            .find(|&i| g.row[i] == 5 && g.col[i] == 5)
            .unwrap();
        let want = 0.6 * att.evaluate(4.0);
        assert_eq!(c.intensity.as_ref().unwrap().values[centre], want as f32);
        assert!((c.x[centre] - 4.0).abs() < 1e-12 && c.y[centre].abs() < 1e-12);
        assert_eq!(c.field("label").unwrap().data.get_f64(centre), 7.0);
        assert_eq!(
            c.field("incidence_true_deg").unwrap().data.get_f64(centre),
            0.0
        );
        assert_eq!(
            c.len(),
            121,
            "every ray within ±5° hits the 2 m wall at 4 m"
        );
    }

    #[test]
    fn same_seed_same_scan_other_seed_other_noise() {
        let receiver = Receiver {
            range_noise_m: 0.004,
            intensity_noise: 0.05,
            dropout: 0.1,
            ..Default::default()
        };
        let scene = wall(0.5, 6.0);
        let a = scan(&scene, &scanner(0.5), &receiver, 42);
        let b = scan(&scene, &scanner(0.5), &receiver, 42);
        let c = scan(&scene, &scanner(0.5), &receiver, 43);
        assert_eq!(a.cloud, b.cloud);
        assert_ne!(a.cloud.x, c.cloud.x);
        let kept = a.cloud.len() as f64 / (21.0 * 21.0);
        assert!((kept - 0.9).abs() < 0.06, "dropout 10 %: kept {kept}");
    }
}
