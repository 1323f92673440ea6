//! Imitation learning with burn: clips from recorded sessions, the thesis's three networks,
//! training and evaluation, and the trained network as a policy.
//!
//! Nothing here imports Bevy: training needs recorded files, not the engine. Tensors run on
//! burn's `flex` CPU backend unless a GPU backend feature is enabled (see the README).

pub mod data;
pub mod eval;
pub mod flight;
pub mod kernels;
pub mod model;
pub mod train;

pub use data::{Clip, ClipBatcher, ClipDataset, Recordings, SplitMode, Window};
pub use flight::{LearnedPolicy, RunError};
pub use model::{CAUSAL_REACH, FcInput, ModelConfig, ModelKind, Net, Temporal};
pub use train::{Preset, TrainConfig, Trainer};
