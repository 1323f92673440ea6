//! Scene files: the shipped maps load, edits take effect, and bad files get clear errors.

use std::path::Path;

use bevy::prelude::*;
use kestrel::components::drone::Drone;
use kestrel::components::scene::{ObstacleIndex, Wall};
use kestrel::scene::{Scene, SceneError};
use kestrel::vocab::{Command, Outcome};

use crate::common::{Hold, corridor, fly, scene, shipped, test_app};

fn error_of(text: &str) -> String {
    match Scene::parse(text, Path::new("scenes/bad.ron")) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn shipped_scenes_load_with_their_obstacles() {
    for (name, at_least) in [
        ("test_1.ron", 10),
        ("test_2.ron", 15),
        ("test_3.ron", 20),
        ("test_4.ron", 28),
    ] {
        let scene = shipped(name);
        assert!(
            scene.layout.len() >= at_least,
            "{name}: {} obstacles",
            scene.layout.len()
        );
        assert_eq!(scene.length, 24.0, "{name}: the thesis's maps run 0 → 24 m");
    }
    let train = shipped("train.ron");
    assert!(
        train.obstacles.is_empty() && train.layout.len() >= 12,
        "train.ron is generated"
    );
    // Its layouts mix densities: counts and gaps vary from seed to seed.
    let counts: std::collections::BTreeSet<usize> = (0..20)
        .map(|seed| train.with_generator_seed(seed).layout.len())
        .collect();
    assert!(counts.len() >= 5, "obstacle counts per layout: {counts:?}");
    assert!(
        (0..20).any(|seed| train.with_generator_seed(seed).layout.len() >= 28),
        "some layouts are as dense as test_4: {counts:?}"
    );
    // dense.ron is the hard end of that mix.
    let dense = shipped("dense.ron");
    assert!(
        (0..20).all(|seed| dense.with_generator_seed(seed).layout.len() >= 24),
        "dense.ron: every layout has 24 obstacles or more"
    );
    let test_4 = shipped("test_4.ron");
    let density = |s: &Scene| s.layout.len() as f32 / (s.length * s.width);
    assert!(
        (1..=3).all(|i| density(&shipped(&format!("test_{i}.ron"))) < density(&test_4)),
        "test_4 is the densest map"
    );
}

#[test]
fn every_spawned_entity_is_named_and_the_layout_is_spawned_in_full() {
    let scene = shipped("test_2.ron");
    let mut app = test_app(&scene, 0, Box::new(Hold(Command::Straight)));
    let world = app.world_mut();
    let obstacles = world.query::<(&ObstacleIndex, &Name)>().iter(world).count();
    let walls = world
        .query_filtered::<&Name, With<Wall>>()
        .iter(world)
        .count();
    let drones = world
        .query_filtered::<&Name, With<Drone>>()
        .iter(world)
        .count();
    assert_eq!((obstacles, walls, drones), (scene.layout.len(), 2, 1));
}

#[test]
fn an_edited_scene_is_flown_as_edited() {
    // A pole placed straight ahead ends a straight flight just before it.
    let pole = corridor(6.0, "obstacles: [Cylinder(x: 10.0, z: 0.0, radius: 0.5)]");
    let episode = fly(&pole, 0, Box::new(Hold(Command::Straight)));
    assert_eq!(episode.outcome, Some(Outcome::Collision));
    // Centre stops 0.5 + 0.2 + 0.05 m short of the pole's centre, to within one 2.5 cm step.
    assert!(
        (episode.farthest_x - 9.25).abs() < 0.03,
        "stopped at {}",
        episode.farthest_x
    );
    let moved = corridor(6.0, "obstacles: [Cylinder(x: 10.0, z: 2.0, radius: 0.5)]");
    let episode = fly(&moved, 0, Box::new(Hold(Command::Straight)));
    assert_eq!(episode.outcome, Some(Outcome::Success));
}

#[test]
fn syntax_errors_name_file_line_and_column() {
    let text = "(\n    name: \"x\",\n    width: 8.0\n    length: 24.0,\n)";
    let e = error_of(text);
    assert!(e.starts_with("scenes/bad.ron:4:"), "{e}");
    assert!(e.contains("Expected"), "says what was expected: {e}");
}

#[test]
fn bad_values_and_unknown_fields_are_located() {
    let e = error_of("(name: \"x\",\n obstacles: [Cylinder(x: 5.0, z: 0.0, radius: -0.3)])");
    assert!(e.starts_with("scenes/bad.ron:2:"), "{e}");
    assert!(e.contains("expected a positive number, found -0.3"), "{e}");
    let e = error_of("(name: \"x\", widht: 8.0)");
    assert!(
        e.starts_with("scenes/bad.ron:1:") && e.contains("widht"),
        "{e}"
    );
    let e = error_of("(name: \"x\", surfaces: (sky: 1.5))");
    assert!(e.contains("expected a number in 0–1, found 1.5"), "{e}");
}

#[test]
fn impossible_maps_name_the_offending_item() {
    let e = error_of(
        "(name: \"x\", width: 4.0, obstacles: [Cylinder(x: 3, z: 1, radius: 0.2), Box(x: 6.0, z: 7.0, size_x: 1.0, size_z: 1.0)])",
    );
    assert!(
        e.contains("obstacles[1]") && e.contains("outside the side walls"),
        "{e}"
    );
    let e = error_of("(name: \"x\", obstacles: [Cylinder(x: 0.2, z: 0.0, radius: 0.3)])");
    assert!(e.contains("obstacles[0]") && e.contains("start"), "{e}");
    let e = error_of("(name: \"x\", width: 1.0, start: (jitter_z: 0.4))");
    assert!(e.contains("start") && e.contains("side wall"), "{e}");
}

#[test]
fn a_missing_file_is_named_with_the_shipped_maps() {
    let err = Scene::load("scenes/no_such_map.ron").unwrap_err();
    assert!(matches!(err, SceneError::Unknown { .. }));
    let e = err.to_string();
    assert!(
        e.starts_with("scenes/no_such_map.ron: no such scene file")
            && e.contains("test_1, test_2, test_3, test_4, train, dense, validation"),
        "{e}"
    );
}

#[test]
fn shipped_maps_resolve_by_name_and_a_file_that_exists_wins() {
    // By bare name, by file name and by repository path: the shipped text, whatever the
    // working directory (the tests run in the repository, where the files exist too).
    let file = Scene::load("scenes/test_2.ron").unwrap();
    for name in ["test_2", "test_2.ron"] {
        assert_eq!(Scene::load(name).unwrap(), file, "{name}");
    }
    // A path that exists is that file, even where its name is a shipped one's.
    let dir = std::env::temp_dir().join(format!("kestrel-shipped-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mine = dir.join("test_2.ron");
    std::fs::write(&mine, "(name: \"mine\", obstacles: [])").unwrap();
    assert_eq!(Scene::load(&mine).unwrap().name, "mine");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn generator_layouts_depend_on_the_seed_only() {
    let a = scene("(name: \"g\", generator: Some((seed: 9, count: 20)))");
    let b = scene("(name: \"g\", generator: Some((seed: 9, count: 20)))");
    assert_eq!(a.layout, b.layout);
    assert_ne!(a.layout, a.with_generator_seed(10).layout);
    assert_eq!(
        a.with_generator_seed(10).layout,
        b.with_generator_seed(10).layout
    );
}

/// Found by `fuzz scene`: a huge generator count overflowed the layout's allocation (a
/// panic), and a merely large one would have run the rejection sampler for minutes.
#[test]
fn a_generator_asking_for_too_many_obstacles_is_refused_not_a_crash() {
    for generator in [
        "(seed: 1, count: 12, count_range: Some((12, 18446744073709551615)))",
        "(seed: 1, count: 1000000)",
    ] {
        let err = error_of(&format!(r#"(name: "g", generator: Some({generator}))"#));
        assert!(
            err.starts_with("scenes/bad.ron: generator: at most 300 obstacles"),
            "{err}"
        );
    }
    let fine = r#"(name: "g", generator: Some((seed: 1, count: 300, min_gap: 0.1)))"#;
    assert!(Scene::parse(fine, Path::new("ok.ron")).is_ok());
}

/// Found by `fuzz scene`: `1e39` reads as an f32 infinity, and a generator range of it
/// panicked in the random sampler.
#[test]
fn numbers_too_large_for_f32_are_refused_naming_the_field() {
    let err = error_of(
        r#"(name: "g", generator: Some((seed: 1, count: 5, radius_range: (0.2, 1.1e39))))"#,
    );
    assert_eq!(
        err,
        "scenes/bad.ron: generator.radius_range: inf is not a finite number"
    );
    let err = error_of(r#"(name: "s", start: (x: 0.0, z: 0.0, yaw_deg: -1e40))"#);
    assert!(
        err.contains("start.yaw_deg: -inf is not a finite number"),
        "{err}"
    );
}
