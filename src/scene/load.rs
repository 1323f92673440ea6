//! Reading a scene file: RON parsing with file:line:column errors, then validation.

use std::path::Path;

use bevy::math::Vec2;

use super::{Generator, Obstacle, Scene, SceneError};

/// The most obstacles a generator may place (the test maps have at most 40); more would take
/// the rejection sampler minutes.
pub const MAX_GENERATED: usize = 300;

impl Scene {
    /// Reads, validates and expands a scene file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, SceneError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses scene text; `path` is only used to name the source in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, SceneError> {
        let scene: Scene = ron::from_str(text).map_err(|e| SceneError::Syntax {
            path: path.to_owned(),
            line: e.span.start.line,
            column: e.span.start.col,
            message: e.code.to_string(),
        })?;
        scene.validate().map_err(|message| SceneError::Invalid {
            path: path.to_owned(),
            message,
        })?;
        let seed = scene.generator.as_ref().map_or(0, |g| g.seed);
        Ok(scene.with_generator_seed(seed))
    }

    /// The same map with its generator re-seeded: a fresh random layout.
    pub fn with_generator_seed(&self, seed: u64) -> Self {
        let mut scene = self.clone();
        scene.layout = scene.obstacles.clone();
        if let Some(mut generator) = scene.generator.take() {
            generator.seed = seed;
            scene.layout.extend(generator.generate(&scene));
            scene.generator = Some(generator);
        }
        scene
    }

    /// Checks what serde cannot: relations between fields.
    fn validate(&self) -> Result<(), String> {
        self.all_finite()?;
        let half = 0.5 * self.width;
        let r = self.drone.radius;
        if self.start.z.abs() + self.start.jitter_z + r >= half {
            return Err(format!(
                "start: z = {} ± {} puts the drone (radius {r} m) into a side wall at z = ±{half}",
                self.start.z, self.start.jitter_z
            ));
        }
        if self.start.x >= self.length {
            return Err(format!(
                "start: x = {} is not before the goal line at x = {}",
                self.start.x, self.length
            ));
        }
        for (i, obstacle) in self.obstacles.iter().enumerate() {
            let c = obstacle.centre();
            if c.y.abs() - obstacle.bounding_radius() >= half {
                return Err(format!(
                    "obstacles[{i}]: centre z = {} lies outside the side walls at z = ±{half}",
                    c.y
                ));
            }
            let start = Vec2::new(self.start.x, self.start.z);
            if c.distance(start) < obstacle.bounding_radius() + r + self.start.jitter_z {
                return Err(format!(
                    "obstacles[{i}]: overlaps the drone's start area around (x {}, z {})",
                    self.start.x, self.start.z
                ));
            }
        }
        self.generator.as_ref().map_or(Ok(()), validate_generator)
    }

    /// The numbers the serde checks leave unbounded must be finite: `1e39` reads as an f32
    /// infinity, which no position, angle or random range survives.
    fn all_finite(&self) -> Result<(), String> {
        let s = &self.start;
        let l = &self.lighting;
        let mut numbers = vec![
            ("start.x".to_owned(), s.x),
            ("start.z".to_owned(), s.z),
            ("start.yaw_deg".to_owned(), s.yaw_deg),
            ("compass.bias_deg".to_owned(), self.compass.bias_deg),
            ("lighting.sun_azimuth_deg".to_owned(), l.sun_azimuth_deg),
            ("lighting.sun_elevation_deg".to_owned(), l.sun_elevation_deg),
        ];
        for (i, o) in self.obstacles.iter().enumerate() {
            let (Obstacle::Cylinder { x, z, .. } | Obstacle::Box { x, z, .. }) = *o;
            numbers.push((format!("obstacles[{i}].x"), x));
            numbers.push((format!("obstacles[{i}].z"), z));
            if let Obstacle::Box { yaw_deg, .. } = *o {
                numbers.push((format!("obstacles[{i}].yaw_deg"), yaw_deg));
            }
        }
        if let Some(g) = &self.generator {
            let ranges = [
                ("x_range", Some(g.x_range)),
                ("radius_range", Some(g.radius_range)),
                ("box_size_range", Some(g.box_size_range)),
                ("shade_range", Some(g.shade_range)),
                ("min_gap_range", g.min_gap_range),
            ];
            for (field, range) in ranges {
                if let Some((lo, hi)) = range {
                    numbers.push((format!("generator.{field}"), lo));
                    numbers.push((format!("generator.{field}"), hi));
                }
            }
        }
        match numbers.into_iter().find(|(_, v)| !v.is_finite()) {
            Some((field, v)) => Err(format!("{field}: {v} is not a finite number")),
            None => Ok(()),
        }
    }
}

/// Checks a generator's ranges: each (low, high), sizes positive, shades in 0–1, and at
/// most [`MAX_GENERATED`] obstacles.
fn validate_generator(g: &Generator) -> Result<(), String> {
    for (field, (lo, hi)) in [
        ("x_range", g.x_range),
        ("radius_range", g.radius_range),
        ("box_size_range", g.box_size_range),
        ("shade_range", g.shade_range),
    ] {
        if lo > hi {
            return Err(format!(
                "generator.{field}: ({lo}, {hi}) is not (low, high)"
            ));
        }
    }
    let most = g.count_range.map_or(g.count, |(_, hi)| hi.max(g.count));
    if most > MAX_GENERATED {
        return Err(format!(
            "generator: at most {MAX_GENERATED} obstacles are generated, {most} asked for (count / count_range)"
        ));
    }
    if let Some((lo, hi)) = g.count_range
        && lo > hi
    {
        return Err(format!(
            "generator.count_range: ({lo}, {hi}) is not (low, high)"
        ));
    }
    if let Some((lo, hi)) = g.min_gap_range
        && !(0.0 <= lo && lo <= hi)
    {
        return Err(format!(
            "generator.min_gap_range: ({lo}, {hi}) is not (low, high) with low ≥ 0"
        ));
    }
    if g.radius_range.0 <= 0.0 || g.box_size_range.0 <= 0.0 {
        return Err("generator: obstacle sizes must be positive".into());
    }
    if g.shade_range.0 < 0.0 || g.shade_range.1 > 1.0 {
        return Err("generator.shade_range: shades lie in 0–1".into());
    }
    Ok(())
}
