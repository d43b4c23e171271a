//! Scene files in TOML: the scanner, named materials and placed objects.
//!
//! ```toml
//! seed = 1                          # optional; --seed overrides it
//!
//! [scanner]
//! type = "terrestrial"              # terrestrial | line | spinning
//! position = [0, 0, 1.5]
//! rotation_deg = [0, 0, 0]          # about x, y, z, applied in that order
//! azimuth_deg = [-45, 45, 0.1]      # terrestrial: first, last, step
//! elevation_deg = [-20, 30, 0.1]
//! # line:     fan_deg = [-90, 90, 0.5] and pan_deg = [-30, 30, 0.25]
//! # spinning: beams = 64, top_deg = 2, bottom_deg = -24.8 (or beams_deg = [...]),
//! #           azimuth_step_deg = 0.17
//! range_noise_m = 0.004
//! intensity_noise = 0.02            # relative σ
//! quantisation = "float"            # float | 8bit | 16bit
//! max_range_m = 120
//! dropout = 0.0                     # probability a return is lost
//! beam_divergence_mrad = 0.0        # footprint: 0 casts one ray, else 7
//!
//! [scanner.attenuation]             # as calibration.toml's [attenuation]
//! model = "inverse-square"
//! a = 16.0
//! near = 0.0
//!
//! [[material]]
//! name = "aluminium"
//! model = "blinn-phong"             # lambertian | blinn-phong | gaussian | beckmann | oren-nayar
//! kd = 0.35
//! ks = 0.4                          # k_BP for blinn-phong
//! n = 30                            # or m (gaussian), B (beckmann), sigma (oren-nayar)
//! roughness_deg = 1.0               # σ of the micro-normal tilt
//!
//! [[object]]
//! shape = "plane"                   # plane | box | sphere | cylinder | mesh
//! material = "aluminium"
//! position = [6, 0, 0]
//! normal = [-1, 0, 0]               # plane only; or rotation_deg
//! size = [0.6, 0.6]                 # plane: width, height (omit: unbounded); box: x, y, z
//! radius = 0.5                      # sphere, cylinder
//! height = 2.0                      # cylinder (along its local z)
//! path = "statue.ply"               # mesh: .ply or .obj, relative to this file
//! scale = 1.0                       # mesh
//! label = 1                         # object id; default: its 1-based index
//! ```

use super::scan::{Material, Object, Scene};
use super::scanner::{LineScanner, Quantisation, Receiver, Scanner, Spinning, Terrestrial};
use super::shapes::Shape;
use crate::reflectance::{model_by_name, Attenuation};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub seed: Option<u64>,
    pub scanner: ScannerSpec,
    #[serde(rename = "material", default)]
    pub materials: Vec<MaterialSpec>,
    #[serde(rename = "object", default)]
    pub objects: Vec<ObjectSpec>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScannerSpec {
    #[serde(rename = "type")]
    pub kind: String,
    #[serde(default)]
    pub position: [f64; 3],
    #[serde(default)]
    pub rotation_deg: [f64; 3],
    pub azimuth_deg: Option<[f64; 3]>,
    pub elevation_deg: Option<[f64; 3]>,
    pub fan_deg: Option<[f64; 3]>,
    pub pan_deg: Option<[f64; 3]>,
    pub beams: Option<usize>,
    pub top_deg: Option<f64>,
    pub bottom_deg: Option<f64>,
    pub beams_deg: Option<Vec<f64>>,
    pub azimuth_step_deg: Option<f64>,
    #[serde(default)]
    pub range_noise_m: f64,
    #[serde(default)]
    pub intensity_noise: f64,
    #[serde(default = "default_quantisation")]
    pub quantisation: String,
    #[serde(default = "default_max_range")]
    pub max_range_m: f64,
    #[serde(default)]
    pub dropout: f64,
    #[serde(default)]
    pub beam_divergence_mrad: f64,
    pub attenuation: Option<Attenuation>,
}

impl ScannerSpec {
    /// The same scan pattern with `other`'s receiver (noise, quantisation,
    /// range limit, dropout, beam divergence and Z_att): the same sensor
    /// scanning a different scene.
    pub fn with_receiver_of(&self, other: &ScannerSpec) -> ScannerSpec {
        ScannerSpec {
            range_noise_m: other.range_noise_m,
            intensity_noise: other.intensity_noise,
            quantisation: other.quantisation.clone(),
            max_range_m: other.max_range_m,
            dropout: other.dropout,
            beam_divergence_mrad: other.beam_divergence_mrad,
            attenuation: other.attenuation.clone(),
            ..self.clone()
        }
    }
}

fn default_quantisation() -> String {
    "float".into()
}

fn default_max_range() -> f64 {
    200.0
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    pub name: String,
    pub model: String,
    pub kd: f64,
    pub ks: Option<f64>,
    pub n: Option<f64>,
    pub m: Option<f64>,
    #[serde(rename = "B")]
    pub b: Option<f64>,
    pub sigma: Option<f64>,
    #[serde(default)]
    pub roughness_deg: f64,
    /// Where the values come from (free text, kept in the sidecar).
    pub source: Option<String>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    pub shape: String,
    pub material: String,
    #[serde(default)]
    pub position: [f64; 3],
    pub rotation_deg: Option<[f64; 3]>,
    pub normal: Option<[f64; 3]>,
    pub size: Option<Vec<f64>>,
    pub radius: Option<f64>,
    pub height: Option<f64>,
    /// Mesh: a `.ply` or `.obj` file, relative to the scene file.
    pub path: Option<String>,
    /// Mesh: a uniform scale applied before the pose.
    pub scale: Option<f64>,
    pub label: Option<u32>,
}

/// What is wrong with a scene file (the caller adds the file name).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct SceneError(pub String);

fn err<T>(msg: impl Into<String>) -> Result<T, SceneError> {
    Err(SceneError(msg.into()))
}

fn rotation(deg: [f64; 3]) -> UnitQuaternion<f64> {
    let [rx, ry, rz] = deg.map(f64::to_radians);
    // x first, then y, then z (extrinsic).
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rz)
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), ry)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), rx)
}

fn pose(position: [f64; 3], rot: UnitQuaternion<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(position[0], position[1], position[2]),
        rot,
    )
}

/// A scene ready to scan.
#[derive(Clone, Debug)]
pub struct LoadedScene {
    pub scene: Scene,
    pub scanner: Scanner,
    pub receiver: Receiver,
    pub seed: Option<u64>,
    /// Material sources, by material index (for the sidecar).
    pub sources: Vec<Option<String>>,
}

impl SceneFile {
    pub fn parse(text: &str) -> Result<SceneFile, SceneError> {
        toml::from_str(text).map_err(|e| SceneError(e.to_string()))
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Builds the scene, checking every name and value; mesh paths are
    /// relative to the current folder.
    pub fn load(&self) -> Result<LoadedScene, SceneError> {
        self.load_from(std::path::Path::new("."))
    }

    /// Builds the scene with mesh paths relative to `base`.
    pub fn load_from(&self, base: &std::path::Path) -> Result<LoadedScene, SceneError> {
        let mut materials: Vec<Material> = Vec::new();
        let mut sources = Vec::new();
        for m in &self.materials {
            let material = m.material()?;
            if materials.iter().any(|x| x.name == m.name) {
                return err(format!("material '{}' is defined twice", m.name));
            }
            materials.push(material);
            sources.push(m.source.clone());
        }
        let objects = self
            .objects
            .iter()
            .enumerate()
            .map(|(i, o)| o.object(i, &materials, base))
            .collect::<Result<Vec<_>, _>>()?;
        let s = &self.scanner;
        Ok(LoadedScene {
            scene: Scene { objects, materials },
            scanner: s.scanner()?,
            receiver: s.receiver()?,
            seed: self.seed,
            sources,
        })
    }
}

impl MaterialSpec {
    /// The material, its parameters checked against the model's bounds.
    fn material(&self) -> Result<Material, SceneError> {
        let m = self;
        let Some(model) = model_by_name(&m.model) else {
            return err(format!(
                "material '{}': unknown model '{}' (lambertian, blinn-phong, gaussian, beckmann, oren-nayar)",
                m.name, m.model
            ));
        };
        let mut params = Vec::new();
        for (k, &name) in model.parameter_names().iter().enumerate() {
            let v = match name {
                "kd" => Some(m.kd),
                "ks" => m.ks,
                "n" => m.n,
                "m" => m.m,
                "B" => m.b,
                "sigma" => m.sigma,
                _ => None,
            };
            let Some(v) = v else {
                return err(format!(
                    "material '{}': model {} needs '{name}'",
                    m.name,
                    model.name()
                ));
            };
            let (lo, hi) = model.bounds()[k];
            if !(lo..=hi).contains(&v) {
                return err(format!(
                    "material '{}': {name} = {v} is outside [{lo}, {hi}]",
                    m.name
                ));
            }
            params.push(v);
        }
        Ok(Material {
            name: m.name.clone(),
            model,
            params,
            roughness_deg: m.roughness_deg.max(0.0),
        })
    }
}

impl ObjectSpec {
    /// Object i (numbered from 1 in messages), its material found by name.
    fn object(
        &self,
        i: usize,
        materials: &[Material],
        base: &std::path::Path,
    ) -> Result<Object, SceneError> {
        let what = format!("object {} ({})", i + 1, self.shape);
        let Some(material) = materials.iter().position(|m| m.name == self.material) else {
            return err(format!("{what}: no material named '{}'", self.material));
        };
        let mut rot = rotation(self.rotation_deg.unwrap_or([0.0; 3]));
        let shape = match self.shape.as_str() {
            "plane" => {
                if let Some(n) = self.normal {
                    rot = rotation_to_normal(&what, n)?;
                }
                let half_extents = match &self.size {
                    None => None,
                    Some(_) => {
                        let s = self.size_of(&what, 2)?;
                        Some([s[0] / 2.0, s[1] / 2.0])
                    }
                };
                Shape::Plane { half_extents }
            }
            "box" => {
                let s = self.size_of(&what, 3)?;
                Shape::Cuboid {
                    half_extents: [s[0] / 2.0, s[1] / 2.0, s[2] / 2.0],
                }
            }
            "sphere" => Shape::Sphere {
                radius: positive(&what, self.radius, "radius")?,
            },
            "cylinder" => Shape::Cylinder {
                radius: positive(&what, self.radius, "radius")?,
                half_height: positive(&what, self.height, "height")? / 2.0,
            },
            "mesh" => self.mesh(&what, base)?,
            other => {
                return err(format!(
                    "object {}: unknown shape '{other}' (plane, box, sphere, cylinder, mesh)",
                    i + 1
                ))
            }
        };
        Ok(Object {
            shape,
            pose: pose(self.position, rot),
            material,
            label: self.label.unwrap_or(i as u32 + 1),
        })
    }

    fn size_of(&self, what: &str, n: usize) -> Result<Vec<f64>, SceneError> {
        match &self.size {
            Some(s) if s.len() == n && s.iter().all(|v| *v > 0.0) => Ok(s.clone()),
            Some(s) => err(format!("{what}: size needs {n} positive values, has {s:?}")),
            None => err(format!("{what}: needs size")),
        }
    }

    /// A mesh from a .ply or .obj file (relative to `base`), scaled.
    fn mesh(&self, what: &str, base: &std::path::Path) -> Result<Shape, SceneError> {
        let Some(rel) = &self.path else {
            return err(format!("{what}: needs path (a .ply or .obj file)"));
        };
        let (mut v, t) = crate::io::mesh::read_mesh(&base.join(rel))
            .map_err(|e| SceneError(format!("{what}: {e}")))?;
        let scale = self.scale.unwrap_or(1.0);
        if !(scale > 0.0 && scale.is_finite()) {
            return err(format!("{what}: scale = {scale} must be positive"));
        }
        for p in &mut v {
            *p = p.map(|c| c * scale);
        }
        let mesh =
            super::mesh::TriMesh::new(v, t).map_err(|e| SceneError(format!("{what}: {e}")))?;
        Ok(Shape::Mesh(std::sync::Arc::new(mesh)))
    }
}

fn positive(what: &str, v: Option<f64>, name: &str) -> Result<f64, SceneError> {
    match v {
        Some(x) if x > 0.0 && x.is_finite() => Ok(x),
        Some(x) => err(format!("{what}: {name} = {x} must be positive")),
        None => err(format!("{what}: needs {name}")),
    }
}

/// The rotation that takes the plane's +z to `n`.
fn rotation_to_normal(what: &str, n: [f64; 3]) -> Result<UnitQuaternion<f64>, SceneError> {
    let n = Vector3::from(n);
    if n.norm() == 0.0 {
        return err(format!("{what}: normal is zero"));
    }
    Ok(
        UnitQuaternion::rotation_between(&Vector3::z(), &n).unwrap_or_else(|| {
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        }),
    )
}

impl ScannerSpec {
    /// [first, last, step] of an angle sweep, checked.
    fn sweep(&self, v: Option<[f64; 3]>, name: &str) -> Result<(f64, f64, f64), SceneError> {
        match v {
            Some([a, b, c]) if c > 0.0 && b >= a => Ok((a, b, c)),
            Some(v) => err(format!(
                "scanner: {name} must be [first, last, step] with step > 0, has {v:?}"
            )),
            None => err(format!("scanner: a {} scanner needs {name}", self.kind)),
        }
    }

    /// The scanner's geometry: its pose and the rays it casts.
    fn scanner(&self) -> Result<Scanner, SceneError> {
        let s = self;
        let scanner_pose = pose(s.position, rotation(s.rotation_deg));
        Ok(match s.kind.as_str() {
            "terrestrial" => Scanner::Terrestrial(Terrestrial {
                pose: scanner_pose,
                azimuth_deg: s.sweep(s.azimuth_deg, "azimuth_deg")?,
                elevation_deg: s.sweep(s.elevation_deg, "elevation_deg")?,
            }),
            "line" => Scanner::Line(LineScanner {
                pose: scanner_pose,
                fan_deg: s.sweep(s.fan_deg, "fan_deg")?,
                pan_deg: s.sweep(s.pan_deg, "pan_deg")?,
            }),
            "spinning" => {
                let step = match s.azimuth_step_deg {
                    Some(v) if v > 0.0 => v,
                    _ => return err("scanner: a spinning scanner needs azimuth_step_deg > 0"),
                };
                match (&s.beams_deg, s.beams, s.top_deg, s.bottom_deg) {
                    (Some(b), _, _, _) if !b.is_empty() => Scanner::Spinning(Spinning {
                        pose: scanner_pose,
                        beams_deg: b.clone(),
                        azimuth_step_deg: step,
                    }),
                    (None, Some(n), Some(t), Some(b)) if n > 0 => {
                        Scanner::Spinning(Spinning::even(scanner_pose, n, t, b, step))
                    }
                    _ => return err("scanner: a spinning scanner needs beams_deg, or beams with top_deg and bottom_deg"),
                }
            }
            other => {
                return err(format!(
                    "scanner: unknown type '{other}' (terrestrial, line, spinning)"
                ))
            }
        })
    }

    /// The receiver: noise, attenuation, quantisation, range and dropout, checked.
    fn receiver(&self) -> Result<Receiver, SceneError> {
        let s = self;
        let quantisation = match s.quantisation.as_str() {
            "float" => Quantisation::Float,
            "8bit" => Quantisation::Bits8,
            "16bit" => Quantisation::Bits16,
            other => {
                return err(format!(
                    "scanner: unknown quantisation '{other}' (float, 8bit, 16bit)"
                ))
            }
        };
        let attenuation = s.attenuation.clone().unwrap_or(Attenuation::Polynomial {
            coefficients: vec![1.0],
        });
        attenuation
            .validate()
            .map_err(|e| SceneError(format!("scanner: {e}")))?;
        if !(0.0..1.0).contains(&s.dropout) {
            return err(format!(
                "scanner: dropout = {} must be in [0, 1)",
                s.dropout
            ));
        }
        for (name, v) in [
            ("range_noise_m", s.range_noise_m),
            ("intensity_noise", s.intensity_noise),
            ("beam_divergence_mrad", s.beam_divergence_mrad),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return err(format!("scanner: {name} = {v} must be ≥ 0"));
            }
        }
        Ok(Receiver {
            range_noise_m: s.range_noise_m,
            intensity_noise: s.intensity_noise,
            attenuation,
            quantisation,
            max_range_m: s.max_range_m,
            dropout: s.dropout,
            beam_divergence_mrad: s.beam_divergence_mrad,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SCENE: &str = r#"
seed = 7
[scanner]
type = "terrestrial"
position = [0, 0, 0]
azimuth_deg = [-2, 2, 0.5]
elevation_deg = [-2, 2, 0.5]
[scanner.attenuation]
model = "power"
a = 4.0
b = 1.0
[[material]]
name = "white foam"
model = "lambertian"
kd = 0.85
[[object]]
shape = "plane"
material = "white foam"
position = [5, 0, 0]
normal = [-1, 0, 0]
size = [2, 2]
label = 3
"#;

    #[test]
    fn a_scene_file_loads_and_scans() {
        let loaded = SceneFile::parse(SCENE).unwrap().load().unwrap();
        assert_eq!(loaded.seed, Some(7));
        let sim = super::super::scan(&loaded.scene, &loaded.scanner, &loaded.receiver, 7);
        assert_eq!(sim.cloud.len(), 81);
        assert_eq!(sim.materials, vec!["white foam".to_string()]);
        // Centre ray: kd · a / r at normal incidence.
        let c = &sim.cloud;
        let g = c.grid.as_ref().unwrap();
        let i = (0..c.len())
            .find(|&i| g.row[i] == 4 && g.col[i] == 4)
            .unwrap();
        assert!((c.intensity.as_ref().unwrap().values[i] as f64 - 0.85 * 4.0 / 5.0).abs() < 1e-6);
    }

    #[test]
    fn a_mesh_object_is_read_relative_to_the_scene() {
        let dir = tempfile::tempdir().unwrap();
        // A 2 m square wall as two triangles in an OBJ, facing -x at x = 5.
        std::fs::write(
            dir.path().join("wall.obj"),
            "v 5 -1 -1\nv 5 1 -1\nv 5 1 1\nv 5 -1 1\nf 1 2 3 4\n",
        )
        .unwrap();
        let text = SCENE.replace(
            "shape = \"plane\"\nmaterial = \"white foam\"\nposition = [5, 0, 0]\nnormal = [-1, 0, 0]\nsize = [2, 2]",
            "shape = \"mesh\"\nmaterial = \"white foam\"\npath = \"wall.obj\"",
        );
        assert!(text.contains("wall.obj"));
        let loaded = SceneFile::parse(&text)
            .unwrap()
            .load_from(dir.path())
            .unwrap();
        let sim = super::super::scan(&loaded.scene, &loaded.scanner, &loaded.receiver, 7);
        assert_eq!(
            sim.cloud.len(),
            81,
            "the mesh wall sees what the plane wall sees"
        );
        let missing = SceneFile::parse(&text)
            .unwrap()
            .load_from(&dir.path().join("nope"))
            .unwrap_err();
        assert!(missing.0.contains("wall.obj"), "{missing}");
    }

    #[test]
    fn mistakes_are_named() {
        let bad = SCENE.replace("kd = 0.85", "kd = 0.85\nn = 3");
        assert!(
            SceneFile::parse(&bad).unwrap().load().is_ok(),
            "extra parameters of other models are allowed"
        );
        let bad = SCENE.replace("model = \"lambertian\"", "model = \"phong\"");
        assert!(SceneFile::parse(&bad)
            .unwrap()
            .load()
            .unwrap_err()
            .0
            .contains("unknown model 'phong'"));
        let bad = SCENE.replace(
            "material = \"white foam\"\nposition",
            "material = \"black foam\"\nposition",
        );
        assert!(SceneFile::parse(&bad)
            .unwrap()
            .load()
            .unwrap_err()
            .0
            .contains("no material named 'black foam'"));
        let bad = SCENE.replace("label = 3", "lable = 3");
        assert!(SceneFile::parse(&bad).unwrap_err().0.contains("lable"));
        let bad = SCENE.replace("model = \"lambertian\"", "model = \"blinn-phong\"");
        assert!(SceneFile::parse(&bad)
            .unwrap()
            .load()
            .unwrap_err()
            .0
            .contains("needs 'ks'"));
    }
}
