//! Reading a scene file: RON parsing with file:line:column errors, then validation.

use std::path::Path;

use bevy::math::Vec2;

use super::structures::MAX_STRUCTURES;
use super::{Generator, Obstacle, Scene, SceneError};

/// The most obstacles a generator may place (the test maps have at most 40); more would take
/// the rejection sampler minutes.
pub const MAX_GENERATED: usize = 300;

impl Scene {
    /// Reads, validates and expands a scene file; where no file of that path exists, the
    /// shipped scene it names (`test_1`, or `scenes/test_1.ron` from another folder:
    /// [`crate::shipped`]).
    pub fn load(path: impl AsRef<Path>) -> Result<Self, SceneError> {
        let path = path.as_ref();
        if let Some(shipped) = crate::shipped::scene(path) {
            return Self::parse(shipped.text, Path::new(shipped.file));
        }
        let text = std::fs::read_to_string(path).map_err(|source| {
            if source.kind() == std::io::ErrorKind::NotFound {
                SceneError::Unknown {
                    path: path.to_owned(),
                    shipped: crate::shipped::scene_names(),
                }
            } else {
                SceneError::Io {
                    path: path.to_owned(),
                    source,
                }
            }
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
            if let Some(width) = generator.draw_width() {
                scene.width = width;
            }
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
        // Hand-placed obstacles must lie inside the narrowest corridor a layout may draw.
        let narrowest = self.generator.as_ref().and_then(|g| g.width_range);
        let half_narrowest = narrowest.map_or(half, |(lo, _)| 0.5 * lo);
        for (i, obstacle) in self.obstacles.iter().enumerate() {
            let c = obstacle.centre();
            if c.y.abs() - obstacle.bounding_radius() >= half_narrowest {
                return Err(format!(
                    "obstacles[{i}]: centre z = {} lies outside the side walls at z = ±{half_narrowest}",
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
        match &self.generator {
            Some(g) => validate_generator(g, self),
            None => Ok(()),
        }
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
        for (field, (lo, hi)) in self.generator.iter().flat_map(Generator::ranges) {
            numbers.push((format!("generator.{field}"), lo));
            numbers.push((format!("generator.{field}"), hi));
        }
        match numbers.into_iter().find(|(_, v)| !v.is_finite()) {
            Some((field, v)) => Err(format!("{field}: {v} is not a finite number")),
            None => Ok(()),
        }
    }
}

impl Generator {
    /// Every (low, high) range of numbers in the generator and its families, named as in
    /// the file (below `generator.`).
    fn ranges(&self) -> Vec<(&'static str, (f32, f32))> {
        let mut ranges = vec![
            ("x_range", self.x_range),
            ("radius_range", self.radius_range),
            ("box_size_range", self.box_size_range),
            ("shade_range", self.shade_range),
        ];
        let optional = [
            ("min_gap_range", self.min_gap_range),
            ("width_range", self.width_range),
        ];
        ranges.extend(optional.into_iter().filter_map(|(f, r)| Some((f, r?))));
        if let Some(b) = &self.barriers {
            ranges.extend([
                ("barriers.reach", b.reach),
                ("barriers.thickness", b.thickness),
            ]);
        }
        if let Some(p) = &self.pockets {
            ranges.extend([
                ("pockets.depth", p.depth),
                ("pockets.mouth", p.mouth),
                ("pockets.thickness", p.thickness),
            ]);
        }
        if let Some(c) = &self.clusters {
            ranges.extend([
                ("clusters.gap", c.gap),
                ("clusters.radius", c.radius),
                ("clusters.slit", c.slit),
            ]);
        }
        ranges
    }

    /// Every structure count range, named as in the file (below `generator.`).
    fn structure_counts(&self) -> Vec<(&'static str, (usize, usize))> {
        [
            ("barriers.count", self.barriers.as_ref().map(|b| b.count)),
            ("pockets.count", self.pockets.as_ref().map(|p| p.count)),
            ("clusters.count", self.clusters.as_ref().map(|c| c.count)),
        ]
        .into_iter()
        .filter_map(|(f, r)| Some((f, r?)))
        .collect()
    }
}

/// `Ok` when `ok`, else the message.
fn require(ok: bool, message: impl FnOnce() -> String) -> Result<(), String> {
    if ok { Ok(()) } else { Err(message()) }
}

/// Checks a generator's ranges: each (low, high), sizes positive, shades in 0–1, at most
/// [`MAX_GENERATED`] obstacles, and the structure families against the corridor and the
/// drone of `scene`.
fn validate_generator(g: &Generator, scene: &Scene) -> Result<(), String> {
    for (field, (lo, hi)) in g.ranges().into_iter().chain(
        g.structure_counts()
            .into_iter()
            .map(|(f, (lo, hi))| (f, (lo as f32, hi as f32))),
    ) {
        require(lo <= hi, || {
            format!("generator.{field}: ({lo}, {hi}) is not (low, high)")
        })?;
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
    validate_width(g, scene)?;
    validate_structures(g, scene)
}

/// The narrowest width a layout may draw must be at least 4 m and hold the start area.
fn validate_width(g: &Generator, scene: &Scene) -> Result<(), String> {
    let Some((lo, hi)) = g.width_range else {
        return Ok(());
    };
    require(lo >= 4.0, || {
        format!(
            "generator.width_range: ({lo}, {hi}): corridors narrower than 4 m are not generated"
        )
    })?;
    let (s, r) = (&scene.start, scene.drone.radius);
    require(s.z.abs() + s.jitter_z + r < 0.5 * lo, || {
        format!(
            "generator.width_range: ({lo}, {hi}): the start area, z = {} ± {} with the drone's radius {r} m, does not fit inside the narrowest corridor ({lo} m wide)",
            s.z, s.jitter_z
        )
    })
}

/// Structure sizes must be positive and their ways through wide enough for the drone: a
/// way must fit the drone's diameter + 0.3 m (so [`super::passage::GENERATOR_CLEARANCE`]
/// on both sides), and so must `min_gap`, or random obstacles could close a way.
fn validate_structures(g: &Generator, scene: &Scene) -> Result<(), String> {
    let counts = g.structure_counts();
    if counts.is_empty() {
        return Ok(());
    }
    // Less a hair, so that 0.7 written in a file passes for the default drone.
    let way = 2.0 * scene.drone.radius + 0.3 - 1e-4;
    let narrowest = g.width_range.map_or(scene.width, |(lo, _)| lo);
    for (field, (_, hi)) in counts {
        require(hi <= MAX_STRUCTURES, || {
            format!("generator.{field}: at most {MAX_STRUCTURES} per layout, {hi} asked for")
        })?;
    }
    let (gap_field, gap) = match g.min_gap_range {
        Some((lo, _)) => ("min_gap_range", lo),
        None => ("min_gap", g.min_gap),
    };
    require(gap >= way, || {
        format!(
            "generator.{gap_field}: barriers, pockets and clusters need a smallest gap of at least {way:.2} m (the drone's diameter + 0.3 m) so that random obstacles cannot close their ways through; found {gap}"
        )
    })?;
    validate_family_sizes(g, scene, way, narrowest)
}

/// The checks of [`validate_structures`] that belong to one family: sizes positive, a
/// barrier's reach and opening, a fence's way through and slits; `way` is the narrowest way
/// the drone fits through and `narrowest` the narrowest corridor width, metres.
fn validate_family_sizes(
    g: &Generator,
    scene: &Scene,
    way: f32,
    narrowest: f32,
) -> Result<(), String> {
    let positive = |field: &str, (lo, _): (f32, f32)| {
        require(lo > 0.0, || {
            format!("generator.{field}: sizes must be positive, found low {lo}")
        })
    };
    if let Some(b) = &g.barriers {
        positive("barriers.reach", b.reach)?;
        positive("barriers.thickness", b.thickness)?;
        require(b.reach.1 <= 0.9, || {
            format!(
                "generator.barriers.reach: a barrier blocks at most 0.9 of the width, found {}",
                b.reach.1
            )
        })?;
        require(way <= b.opening_min && b.opening_min < narrowest, || {
            format!(
                "generator.barriers.opening_min: {} must be at least {way:.2} m (the drone's diameter + 0.3 m) and below the narrowest width, {narrowest} m",
                b.opening_min
            )
        })?;
    }
    if let Some(p) = &g.pockets {
        positive("pockets.depth", p.depth)?;
        positive("pockets.mouth", p.mouth)?;
        positive("pockets.thickness", p.thickness)?;
    }
    if let Some(c) = &g.clusters {
        positive("clusters.radius", c.radius)?;
        let (lo, hi) = c.gap;
        require(way <= lo && hi < narrowest, || {
            format!(
                "generator.clusters.gap: ({lo}, {hi}) must lie between {way:.2} m (the drone's diameter + 0.3 m) and the narrowest width, {narrowest} m"
            )
        })?;
        let (lo, hi) = c.slit;
        let diameter = 2.0 * scene.drone.radius;
        require(0.0 <= lo && hi < diameter, || {
            format!(
                "generator.clusters.slit: ({lo}, {hi}) must lie in 0 – {diameter:.2} m (the drone's diameter), so that only the gap is a way through"
            )
        })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn error_of(generator: &str, start: &str) -> String {
        let text = format!(
            "(name: \"g\", start: ({start}), generator: Some((seed: 1, count: 5, {generator})))"
        );
        match Scene::parse(&text, Path::new("mem.ron")) {
            Ok(_) => panic!("expected an error for {generator}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn bad_family_values_give_errors_naming_the_file_and_the_field() {
        let cases = [
            (
                "width_range: Some((3.0, 8.0))",
                "",
                "generator.width_range: (3, 8)",
            ),
            (
                "width_range: Some((9.0, 5.0))",
                "",
                "generator.width_range: (9, 5)",
            ),
            (
                "width_range: Some((4.0, 6.0))",
                "jitter_z: 1.85",
                "start area",
            ),
            (
                "width_range: Some((4.0, 1e39))",
                "",
                "generator.width_range: inf",
            ),
            (
                "barriers: Some((reach: (0.5, 0.95)))",
                "",
                "generator.barriers.reach",
            ),
            (
                "barriers: Some((reach: (0.7, 0.5)))",
                "",
                "generator.barriers.reach",
            ),
            (
                "barriers: Some((thickness: (0.0, 0.3)))",
                "",
                "generator.barriers.thickness",
            ),
            (
                "barriers: Some((count: (3, 1)))",
                "",
                "generator.barriers.count",
            ),
            (
                "barriers: Some((opening_min: 0.5))",
                "",
                "generator.barriers.opening_min",
            ),
            (
                "min_gap_range: Some((0.5, 1.0)), pockets: Some(())",
                "",
                "generator.min_gap_range",
            ),
            (
                "pockets: Some((depth: (2.0, 1.0)))",
                "",
                "generator.pockets.depth",
            ),
            (
                "pockets: Some((mouth: (0.0, 1.0)))",
                "",
                "generator.pockets.mouth",
            ),
            (
                "pockets: Some((u_fraction: 1.5))",
                "",
                "expected a number in 0–1",
            ),
            (
                "clusters: Some((gap: (0.5, 1.0)))",
                "",
                "generator.clusters.gap",
            ),
            (
                "clusters: Some((gap: (1.0, 9.0)))",
                "",
                "generator.clusters.gap",
            ),
            (
                "clusters: Some((slit: (0.0, 0.5)))",
                "",
                "generator.clusters.slit",
            ),
            (
                "clusters: Some((count: (0, 20)))",
                "",
                "generator.clusters.count",
            ),
            (
                "clusters: Some((radius: (0.1, 1e39)))",
                "",
                "generator.clusters.radius: inf",
            ),
            ("clusters: Some((members: 3))", "", "members"),
        ];
        for (generator, start, field) in cases {
            let e = error_of(generator, start);
            assert!(
                e.starts_with("mem.ron") && e.contains(field),
                "{generator}: {e}"
            );
        }
        let min_gap = error_of("min_gap: 0.5, barriers: Some(())", "");
        assert!(min_gap.contains("generator.min_gap:"), "{min_gap}");
    }

    #[test]
    fn thin_poles_and_every_family_with_defaults_are_valid() {
        let text = r#"(name: "g", generator: Some((seed: 1, count: 20, radius_range: (0.05, 0.06),
            width_range: Some((4.0, 10.0)), barriers: Some(()), pockets: Some(()),
            clusters: Some(()))))"#;
        let scene = Scene::parse(text, Path::new("mem.ron")).expect("valid");
        assert!((4.0..=10.0).contains(&scene.width));
    }
}
