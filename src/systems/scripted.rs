//! The scripted-policy plugin: `expert`, `teacher`, `human-sim` and `straight` in the
//! [`PolicyRegistry`].
//! The core [`crate::SimPlugin`] adds it; they need no model files.

use bevy::prelude::*;

use crate::components::policy::PolicyRegistry;
use crate::policy::expert::Expert;
use crate::policy::human_sim::HumanSim;
use crate::policy::straight::Straight;
use crate::policy::teacher::{Teacher, TeacherConfig};

/// Registers the scripted policies: `expert`, `teacher`, `human-sim` and `straight`.
pub struct BuiltinPoliciesPlugin;

impl Plugin for BuiltinPoliciesPlugin {
    fn build(&self, app: &mut App) {
        let mut registry = app.world_mut().get_resource_or_init::<PolicyRegistry>();
        registry.register(
            "expert",
            "privileged scripted expert: probes the true geometry, steers to the freest heading",
            |_| Ok(Box::new(Expert::default())),
        );
        registry.register(
            "teacher",
            "imitable scripted teacher: decides only from what the camera has seen; teacher[:range=M,memory=S,engage=DEG,release=DEG,inertia=M,horizon=M,clearance=M,plan=0|1]",
            |arg| Ok(Box::new(Teacher::new(TeacherConfig::parse(arg)?))),
        );
        registry.register(
            "human-sim",
            "the teacher as a person at a keyboard flies it: late, with key holds and errors; human-sim[:seed=S,delay=S,hold=S,late=P,over=P,errors=0,<teacher's settings>]",
            |arg| Ok(Box::new(HumanSim::parse(arg)?)),
        );
        registry.register("straight", "always straight: the floor to beat", |_| {
            Ok(Box::new(Straight))
        });
    }
}
