//! Scene entities: markers on the spawned obstacles and walls. The scene itself is plain
//! data in [`crate::scene`].

use bevy::prelude::*;

/// Marks a spawned obstacle entity; the index is its place in [`Scene::layout`].
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
pub struct ObstacleIndex(pub usize);

/// Marks a spawned side-wall entity.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
pub struct Wall;
