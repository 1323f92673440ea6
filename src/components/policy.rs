//! Engine-side policy data: the policy flying each drone and the registry of policies by name.

use std::collections::BTreeMap;
use std::sync::Arc;

use bevy::prelude::*;

use crate::policy::Policy;

/// The policy flying a drone, asked at every decision tick.
#[derive(Component)]
pub struct Pilot(pub Box<dyn Policy>);

/// Builds a policy from the text after `NAME:` in `--policy NAME:ARG` (empty when absent).
pub type PolicyFactory = Arc<dyn Fn(&str) -> Result<Box<dyn Policy>, String> + Send + Sync>;

/// One registered policy.
#[derive(Clone)]
pub struct PolicyEntry {
    /// One line for `--help`.
    pub description: String,
    /// Makes a fresh instance for one episode.
    pub factory: PolicyFactory,
}

/// Every policy a run can choose by name. Policy plugins add themselves here.
#[derive(Resource, Clone, Default)]
pub struct PolicyRegistry {
    entries: BTreeMap<String, PolicyEntry>,
}

/// Why `--policy` could not be satisfied.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// No plugin registered the name.
    #[error("unknown policy `{name}`; registered policies: {known}")]
    Unknown {
        /// The name asked for.
        name: String,
        /// Comma-separated registered names.
        known: String,
    },
    /// The factory rejected its argument (a missing model file, say).
    #[error("policy `{spec}`: {message}")]
    Build {
        /// The full `NAME[:ARG]` asked for.
        spec: String,
        /// The factory's reason.
        message: String,
    },
}

impl PolicyRegistry {
    /// Registers (or replaces) the policy `name`.
    pub fn register(
        &mut self,
        name: &str,
        description: &str,
        factory: impl Fn(&str) -> Result<Box<dyn Policy>, String> + Send + Sync + 'static,
    ) {
        self.entries.insert(
            name.to_owned(),
            PolicyEntry {
                description: description.to_owned(),
                factory: Arc::new(factory),
            },
        );
    }

    /// Registered names with their descriptions, sorted by name.
    pub fn entries(&self) -> impl Iterator<Item = (&str, &str)> {
        self.entries
            .iter()
            .map(|(name, e)| (name.as_str(), e.description.as_str()))
    }

    /// Builds the policy for `NAME` or `NAME:ARG`.
    pub fn create(&self, spec: &str) -> Result<Box<dyn Policy>, PolicyError> {
        let (name, arg) = spec.split_once(':').unwrap_or((spec, ""));
        let entry = self.entries.get(name).ok_or_else(|| PolicyError::Unknown {
            name: name.to_owned(),
            known: self.entries.keys().cloned().collect::<Vec<_>>().join(", "),
        })?;
        (entry.factory)(arg).map_err(|message| PolicyError::Build {
            spec: spec.to_owned(),
            message,
        })
    }
}
