//! The scene (map) format: hand-editable RON files in `scenes/`, read with serde.
//!
//! World frame throughout: x runs along the map (start line x = 0, goal line x = `length`),
//! y is up, z is lateral (+z is on the drone's right when it faces +x). Lengths are metres;
//! angles are degrees in the file (field names end in `_deg`) and radians in code.
//!
//! Plain data, below every engine part: [`load`] reads and validates a file, [`generate`]
//! places a generator's obstacles (with the [`structures`] it may build first), [`passage`]
//! checks that a layout leaves the drone a way through, [`view`] is the scene as the camera
//! sees it.

pub mod generate;
pub mod load;
pub mod passage;
pub mod structures;
pub mod view;

use std::path::PathBuf;

use bevy::prelude::{Resource, Vec2};
use serde::{Deserialize, Deserializer, Serialize};

use structures::{Barriers, Clusters, Pockets};
use view::Footprint;

/// A map, as read from a scene file, with its generated obstacles already filled in.
#[derive(Resource, Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Short name used in reports.
    pub name: String,
    /// Distance from the start line to the goal line along +x, metres.
    #[serde(default = "default_length", deserialize_with = "positive")]
    pub length: f32,
    /// Distance between the inner faces of the two side walls, metres; the walls sit at
    /// z = ±width/2.
    #[serde(default = "default_width", deserialize_with = "positive")]
    pub width: f32,
    /// Flight altitude of the drone's centre above the floor, metres.
    #[serde(default = "default_altitude", deserialize_with = "positive")]
    pub altitude: f32,
    /// Where and how the drone starts.
    #[serde(default)]
    pub start: Start,
    /// Flight dynamics of the drone.
    #[serde(default)]
    pub drone: DroneParams,
    /// An episode that has reached neither the goal nor an obstacle after this long ends as a
    /// timeout, simulated seconds.
    #[serde(default = "default_timeout", deserialize_with = "positive")]
    pub timeout_s: f32,
    /// The light a camera sees the scene in.
    #[serde(default)]
    pub lighting: Lighting,
    /// Shading of the floor, the walls and the sky.
    #[serde(default)]
    pub surfaces: Surfaces,
    /// The drone's camera.
    #[serde(default)]
    pub camera: CameraParams,
    /// The drone's compass: the heading the learned policies read. Exact by default.
    #[serde(default)]
    pub compass: CompassParams,
    /// Seeded per-episode and per-frame variation of what the camera sees. All zero (off)
    /// by default.
    #[serde(default)]
    pub randomization: Randomization,
    /// Obstacles placed by hand.
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
    /// Obstacles placed procedurally, added after the hand-placed ones.
    #[serde(default)]
    pub generator: Option<Generator>,
    /// The full layout: `obstacles` followed by what `generator` made. Filled in on load.
    #[serde(skip)]
    pub layout: Vec<Obstacle>,
}

/// The drone's start pose and its per-trial random jitter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Start {
    /// Start position along the map, metres.
    pub x: f32,
    /// Start position across the map, metres.
    pub z: f32,
    /// Start heading, degrees; 0 faces +x (the goal), positive turns left (towards −z).
    pub yaw_deg: f32,
    /// Half-width of the uniform jitter added to `z` each trial, metres.
    #[serde(deserialize_with = "non_negative")]
    pub jitter_z: f32,
    /// Half-width of the uniform jitter added to `yaw_deg` each trial, degrees.
    #[serde(deserialize_with = "non_negative")]
    pub jitter_yaw_deg: f32,
}

impl Default for Start {
    fn default() -> Self {
        Self {
            x: 0.0,
            z: 0.0,
            yaw_deg: 0.0,
            jitter_z: 0.3,
            jitter_yaw_deg: 5.0,
        }
    }
}

/// Flight dynamics: constant forward speed and altitude, incremental heading changes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DroneParams {
    /// Forward speed along the heading, metres per second.
    #[serde(deserialize_with = "non_negative")]
    pub speed: f32,
    /// Yaw rate while Left or Right is held, degrees per second.
    #[serde(deserialize_with = "positive")]
    pub yaw_rate_deg: f32,
    /// Time constant of the first-order lag from commanded to actual yaw rate, seconds
    /// (0 = instant).
    #[serde(deserialize_with = "non_negative")]
    pub response_s: f32,
    /// Radius of the sphere that stands for the drone's body, metres. Clearance is measured
    /// from this sphere's surface.
    #[serde(deserialize_with = "positive")]
    pub radius: f32,
}

impl Default for DroneParams {
    fn default() -> Self {
        Self {
            speed: 1.5,
            yaw_rate_deg: 60.0,
            response_s: 0.15,
            radius: 0.2,
        }
    }
}

/// Directional light plus ambient light, as a camera will see them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Lighting {
    /// Compass direction the sunlight comes from, degrees from +x towards −z.
    pub sun_azimuth_deg: f32,
    /// Height of the sun above the horizon, degrees.
    pub sun_elevation_deg: f32,
    /// Strength of the directional light, 0–1.
    #[serde(deserialize_with = "unit_interval")]
    pub sun_intensity: f32,
    /// Strength of the light that reaches every surface, 0–1.
    #[serde(deserialize_with = "unit_interval")]
    pub ambient: f32,
}

impl Default for Lighting {
    fn default() -> Self {
        Self {
            sun_azimuth_deg: 30.0,
            sun_elevation_deg: 50.0,
            sun_intensity: 0.6,
            ambient: 0.4,
        }
    }
}

/// Shading of the parts of the world that are not obstacles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Surfaces {
    /// The ground plane.
    pub floor: Surface,
    /// Both side walls.
    pub walls: Surface,
    /// Pattern on every obstacle; each obstacle's own `shade` is its base gray level.
    pub obstacles: Texture,
    /// Gray level of the sky, 0 (black) – 1 (white).
    #[serde(deserialize_with = "unit_interval")]
    pub sky: f32,
}

impl Default for Surfaces {
    fn default() -> Self {
        Self {
            floor: Surface {
                shade: 0.45,
                texture: Texture::Checker {
                    size: 1.0,
                    contrast: 0.25,
                },
            },
            walls: Surface {
                shade: 0.7,
                texture: Texture::Checker {
                    size: 0.5,
                    contrast: 0.15,
                },
            },
            obstacles: Texture::Noise {
                scale: 0.15,
                contrast: 0.4,
            },
            sky: 0.9,
        }
    }
}

/// The drone's forward-looking camera: level, on the nose, pinhole projection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraParams {
    /// Horizontal field of view, degrees; the vertical one follows from 160×120.
    #[serde(deserialize_with = "positive")]
    pub hfov_deg: f32,
}

impl Default for CameraParams {
    fn default() -> Self {
        Self { hfov_deg: 90.0 }
    }
}

/// The compass's errors: what a learned policy reads as its heading is the true heading plus
/// `bias_deg` plus Gaussian noise of standard deviation `noise_deg`, drawn afresh at every
/// decision from the episode seed and the decision's index. Scripted pilots (the expert, the
/// teacher) read the true pose.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CompassParams {
    /// Constant error of every reading, degrees (positive reads further left).
    pub bias_deg: f32,
    /// Standard deviation of each reading's random error, degrees.
    #[serde(deserialize_with = "non_negative")]
    pub noise_deg: f32,
}

/// Randomization half-widths: each value is drawn uniformly in ±half-width around the
/// scene's own, from the episode seed (lighting, shades, textures) or from the episode seed
/// and frame index (sensor effects). Zero turns a knob off.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Randomization {
    /// Sun azimuth, degrees.
    #[serde(deserialize_with = "non_negative")]
    pub sun_azimuth_deg: f32,
    /// Sun elevation, degrees.
    #[serde(deserialize_with = "non_negative")]
    pub sun_elevation_deg: f32,
    /// Sun intensity, 0–1 units.
    #[serde(deserialize_with = "non_negative")]
    pub sun_intensity: f32,
    /// Ambient light, 0–1 units.
    #[serde(deserialize_with = "non_negative")]
    pub ambient: f32,
    /// Gray level of every surface and obstacle, each drawn on its own, 0–1 units.
    #[serde(deserialize_with = "non_negative")]
    pub shade: f32,
    /// Relative change of every texture's size and contrast (0.2 = ±20 %).
    #[serde(deserialize_with = "non_negative")]
    pub texture: f32,
    /// Per-frame brightness gain around 1 (0.1 = ×0.9 – ×1.1).
    #[serde(deserialize_with = "non_negative")]
    pub brightness: f32,
    /// Standard deviation of per-pixel sensor noise, gray levels of 255.
    #[serde(deserialize_with = "non_negative")]
    pub noise: f32,
}

/// Albedo and texture of one surface.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Surface {
    /// Base gray level, 0 (black) – 1 (white).
    #[serde(deserialize_with = "unit_interval")]
    pub shade: f32,
    /// Pattern modulating the base shade.
    #[serde(default)]
    pub texture: Texture,
}

/// A procedural pattern on a surface, in the surface's own metres.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Texture {
    /// No pattern.
    #[default]
    Flat,
    /// Squares of side `size` metres, alternately lighter and darker by `contrast` (0–1).
    Checker {
        /// Side of one square, metres.
        #[serde(deserialize_with = "positive")]
        size: f32,
        /// Relative brightness difference between squares, 0–1.
        #[serde(deserialize_with = "unit_interval")]
        contrast: f32,
    },
    /// Value noise with features about `scale` metres across.
    Noise {
        /// Feature size, metres.
        #[serde(deserialize_with = "positive")]
        scale: f32,
        /// Relative brightness variation, 0–1.
        #[serde(deserialize_with = "unit_interval")]
        contrast: f32,
    },
}

/// One obstacle: a vertical cylinder or a box standing on the floor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Obstacle {
    /// A vertical cylinder (a pole or tree trunk).
    Cylinder {
        /// Centre along the map, metres.
        x: f32,
        /// Centre across the map, metres.
        z: f32,
        /// Radius, metres.
        #[serde(deserialize_with = "positive")]
        radius: f32,
        /// Height above the floor, metres.
        #[serde(default = "default_obstacle_height", deserialize_with = "positive")]
        height: f32,
        /// Gray level, 0–1.
        #[serde(default = "default_obstacle_shade", deserialize_with = "unit_interval")]
        shade: f32,
    },
    /// A box standing on the floor, turned about the vertical axis.
    Box {
        /// Centre along the map, metres.
        x: f32,
        /// Centre across the map, metres.
        z: f32,
        /// Extent along its own x axis, metres.
        #[serde(deserialize_with = "positive")]
        size_x: f32,
        /// Extent along its own z axis, metres.
        #[serde(deserialize_with = "positive")]
        size_z: f32,
        /// Rotation about the vertical axis, degrees (positive turns +x towards −z).
        #[serde(default)]
        yaw_deg: f32,
        /// Height above the floor, metres.
        #[serde(default = "default_obstacle_height", deserialize_with = "positive")]
        height: f32,
        /// Gray level, 0–1.
        #[serde(default = "default_obstacle_shade", deserialize_with = "unit_interval")]
        shade: f32,
    },
}

impl Obstacle {
    /// Centre in the floor plane, metres (x, z).
    pub fn centre(&self) -> Vec2 {
        match *self {
            Obstacle::Cylinder { x, z, .. } | Obstacle::Box { x, z, .. } => Vec2::new(x, z),
        }
    }

    /// Radius of the smallest vertical cylinder around the centre that holds the obstacle,
    /// metres.
    pub fn bounding_radius(&self) -> f32 {
        match *self {
            Obstacle::Cylinder { radius, .. } => radius,
            Obstacle::Box { size_x, size_z, .. } => 0.5 * size_x.hypot(size_z),
        }
    }

    /// Its outline in the floor plane.
    pub fn footprint(&self) -> Footprint {
        match *self {
            Obstacle::Cylinder { x, z, radius, .. } => Footprint::Circle {
                centre: Vec2::new(x, z),
                radius,
            },
            Obstacle::Box {
                x,
                z,
                size_x,
                size_z,
                yaw_deg,
                ..
            } => {
                let yaw = yaw_deg.to_radians();
                Footprint::Rect {
                    centre: Vec2::new(x, z),
                    half: Vec2::new(0.5 * size_x, 0.5 * size_z),
                    axis: Vec2::new(yaw.cos(), -yaw.sin()),
                }
            }
        }
    }

    /// A lower bound on the free distance between this obstacle's footprint and `other`'s,
    /// metres: the exact distance from this footprint to `other`'s bounding circle, so a long
    /// wall is measured by its faces, not by its bounding radius.
    pub fn gap_to(&self, other: &Obstacle) -> f32 {
        self.footprint().distance(other.centre()) - other.bounding_radius()
    }
}

/// Fills a map with random obstacles, reproducibly from `seed`, after the structures
/// (barriers, pockets, fences) of the families that are set; a layout may also draw its
/// corridor width.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Generator {
    /// Seed of the layout; one seed gives one layout.
    pub seed: u64,
    /// Number of random obstacles to place (structures come on top).
    pub count: usize,
    /// When set, each layout draws its obstacle count uniformly from this inclusive range
    /// instead of `count`, so one scene mixes sparse and dense layouts.
    #[serde(default)]
    pub count_range: Option<(usize, usize)>,
    /// When set, each layout draws its `min_gap` uniformly from this range, metres.
    #[serde(default)]
    pub min_gap_range: Option<(f32, f32)>,
    /// Obstacle centres lie in this range along the map, metres.
    #[serde(default = "default_x_range")]
    pub x_range: (f32, f32),
    /// Smallest free gap between any two obstacles, and between an obstacle and a wall,
    /// metres.
    #[serde(default = "default_min_gap", deserialize_with = "non_negative")]
    pub min_gap: f32,
    /// Cylinder radii are drawn uniformly from this range, metres.
    #[serde(default = "default_radius_range")]
    pub radius_range: (f32, f32),
    /// Fraction of obstacles that are boxes rather than cylinders, 0–1.
    #[serde(default, deserialize_with = "unit_interval")]
    pub box_fraction: f32,
    /// Box side lengths are drawn uniformly from this range, metres.
    #[serde(default = "default_box_size_range")]
    pub box_size_range: (f32, f32),
    /// Obstacle gray levels are drawn uniformly from this range, 0–1.
    #[serde(default = "default_shade_range")]
    pub shade_range: (f32, f32),
    /// When set, each layout draws its corridor width (the scene's `width`) uniformly from
    /// this range, metres, at least 4.
    #[serde(default)]
    pub width_range: Option<(f32, f32)>,
    /// Walls across the corridor, placed before the random obstacles. Off by default.
    #[serde(default)]
    pub barriers: Option<Barriers>,
    /// U- and L-shaped pockets opening towards the start, placed before the random
    /// obstacles. Off by default.
    #[serde(default)]
    pub pockets: Option<Pockets>,
    /// Fences across the whole corridor with one way through, placed before the random
    /// obstacles. Off by default.
    #[serde(default)]
    pub clusters: Option<Clusters>,
}

/// Why a scene file could not be used. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("{path}: cannot read scene file: {source}")]
    Io {
        /// The scene file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// No file of that path exists, and it names no shipped scene.
    #[error("{path}: no such scene file, and no shipped map of that name (shipped: {shipped})")]
    Unknown {
        /// The path given.
        path: PathBuf,
        /// The shipped scenes' names.
        shipped: String,
    },
    /// The file is not valid RON or does not match the scene format.
    #[error("{path}:{line}:{column}: {message}")]
    Syntax {
        /// The scene file.
        path: PathBuf,
        /// 1-based line of the error.
        line: usize,
        /// 1-based column of the error.
        column: usize,
        /// What was wrong and what was expected.
        message: String,
    },
    /// The file parses but describes an impossible map.
    #[error("{path}: {message}")]
    Invalid {
        /// The scene file.
        path: PathBuf,
        /// What is impossible, naming the field or obstacle.
        message: String,
    },
}

fn positive<'de, D: Deserializer<'de>>(d: D) -> Result<f32, D::Error> {
    let v = f32::deserialize(d)?;
    if v > 0.0 && v.is_finite() {
        Ok(v)
    } else {
        Err(serde::de::Error::custom(format!(
            "expected a positive number, found {v}"
        )))
    }
}

fn non_negative<'de, D: Deserializer<'de>>(d: D) -> Result<f32, D::Error> {
    let v = f32::deserialize(d)?;
    if v >= 0.0 && v.is_finite() {
        Ok(v)
    } else {
        Err(serde::de::Error::custom(format!(
            "expected a number ≥ 0, found {v}"
        )))
    }
}

fn unit_interval<'de, D: Deserializer<'de>>(d: D) -> Result<f32, D::Error> {
    let v = f32::deserialize(d)?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(serde::de::Error::custom(format!(
            "expected a number in 0–1, found {v}"
        )))
    }
}

fn default_length() -> f32 {
    24.0
}
fn default_width() -> f32 {
    8.0
}
fn default_altitude() -> f32 {
    1.0
}
fn default_timeout() -> f32 {
    60.0
}
fn default_obstacle_height() -> f32 {
    3.0
}
fn default_obstacle_shade() -> f32 {
    0.3
}
fn default_x_range() -> (f32, f32) {
    (3.0, 22.0)
}
fn default_min_gap() -> f32 {
    1.0
}
fn default_radius_range() -> (f32, f32) {
    (0.15, 0.4)
}
fn default_box_size_range() -> (f32, f32) {
    (0.3, 1.0)
}
fn default_shade_range() -> (f32, f32) {
    (0.15, 0.6)
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    fn parse(text: &str) -> Result<Scene, SceneError> {
        Scene::parse(text, Path::new("mem.ron"))
    }

    #[test]
    fn generator_is_reproducible_and_keeps_gaps() {
        let text = r#"(name: "g", generator: Some((seed: 3, count: 25, min_gap: 0.8)))"#;
        let a = parse(text).unwrap();
        let b = parse(text).unwrap();
        assert_eq!(a.layout, b.layout, "one seed must give one layout");
        assert!(a.layout.len() >= 20, "placed only {}", a.layout.len());
        for (i, p) in a.layout.iter().enumerate() {
            for q in &a.layout[i + 1..] {
                let gap =
                    p.centre().distance(q.centre()) - p.bounding_radius() - q.bounding_radius();
                assert!(gap >= 0.8 - 1e-4, "gap {gap} below min_gap");
            }
        }
        assert_ne!(
            a.with_generator_seed(4).layout,
            a.layout,
            "new seed, new layout"
        );
    }

    #[test]
    fn density_ranges_draw_a_count_and_gap_per_layout() {
        let text = r#"(name: "g", generator: Some((seed: 3, count: 5, count_range: Some((10, 30)),
            min_gap_range: Some((0.9, 1.4)))))"#;
        let scene = parse(text).unwrap();
        let mut counts = std::collections::BTreeSet::new();
        for seed in 0..30 {
            let layout = scene.with_generator_seed(seed).layout;
            assert_eq!(
                layout,
                scene.with_generator_seed(seed).layout,
                "reproducible"
            );
            assert!(
                layout.len() <= 30,
                "at most the range's top: {}",
                layout.len()
            );
            for (i, p) in layout.iter().enumerate() {
                for q in &layout[i + 1..] {
                    let gap =
                        p.centre().distance(q.centre()) - p.bounding_radius() - q.bounding_radius();
                    assert!(gap >= 0.9 - 1e-4, "gap {gap} below the range");
                }
            }
            counts.insert(layout.len());
        }
        assert!(counts.len() > 5, "counts vary: {counts:?}");
        let bad = r#"(name: "g", generator: Some((seed: 3, count: 5, count_range: Some((9, 2)))))"#;
        let e = parse(bad).unwrap_err().to_string();
        assert!(e.contains("mem.ron") && e.contains("count_range"), "{e}");
    }
}
