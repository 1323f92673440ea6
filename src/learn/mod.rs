//! Imitation learning with burn: clips from recorded sessions, the thesis's three networks,
//! training and evaluation, and the trained network as a policy.
//!
//! Nothing here imports Bevy: training needs recorded files, not the engine. Tensors run on
//! burn's `flex` CPU backend unless `--backend` picks a GPU one ([`backend`]).

pub mod args;
pub mod backend;
pub mod data;
pub mod eval;
pub mod explain;
pub mod flight;
pub mod kernels;
pub mod model;
pub mod train;

pub use backend::{Backend, set_backend};
pub use data::{Clip, ClipBatcher, ClipDataset, EpisodeSplit, Recordings, Role, SplitMode, Window};
pub use explain::{Explanation, explain};
pub use flight::{LearnedPolicy, RunError};
pub use model::{
    CAUSAL_REACH, ClipShape, Compass, FcInput, MAX_CHANNELS, ModelConfig, ModelKind, Net, Temporal,
};
pub use train::{LrSchedule, Preset, SplitFile, TrainConfig, Trained, Trainer};

/// Makes glibc's allocator keep freed memory for reuse instead of handing it back to the OS,
/// for the rest of the process; the binaries that train call it first, and `trials
/// --explain`.
///
/// A training step allocates and frees tensors of up to tens of MB (a 40×30 3D-CNN step about
/// 100 MB in all). By default glibc maps the larger ones afresh and returns freed memory at
/// the top of the heap, so every step pays for page faults on zeroed pages: a fifth of a
/// 40×30 step on this project's machine (BENCHMARKS.md, "Training speed beside PyTorch").
/// Here blocks up to 32 MB (glibc's largest threshold) come from the heap, and up to 1 GB of
/// freed memory stays with the process. Does nothing on other C libraries.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes the allocator's thresholds; it is called before this
    // process's training threads start.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}
