//! What a crate of one's own policies uses (`use kestrel::prelude::*;`): the `Policy` trait
//! and what it reads and returns, the registry a plugin adds to, the learned policies, and
//! the `trials` command to run them with. Bevy's `App` and `Plugin` come with it, so such a
//! crate needs no Bevy line of its own (`kestrel::bevy` has the rest).

pub use crate::cli::trials_main;
pub use crate::components::policy::PolicyRegistry;
pub use crate::learn::flight::LearnedPolicy;
pub use crate::learn::model::ModelKind;
pub use crate::policy::{Observation, Policy};
pub use crate::systems::learned::LearnedPoliciesPlugin;
pub use crate::vocab::{Command, HEIGHT, WIDTH};
pub use bevy::prelude::{App, Plugin};
