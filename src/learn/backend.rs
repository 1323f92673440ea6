//! Which burn backend trains the networks and runs them in flight: `--backend cpu|wgpu|cuda`
//! on `train`, `dagger`, `trials` and `bench learn`. The CPU is always built; the GPU
//! backends need their cargo feature (README, "GPU backends").

use std::sync::atomic::{AtomicU8, Ordering};

use burn::prelude::Device;
use serde::{Deserialize, Serialize};

/// A burn backend for the networks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// burn's `flex` CPU backend with kestrel's convolution kernels (the default).
    #[default]
    Cpu,
    /// burn's wgpu backend on wgpu's preferred adapter (Vulkan, Metal or DX12; Mesa's
    /// lavapipe on a machine without a GPU). Needs `--features wgpu`.
    Wgpu,
    /// burn's CUDA backend on GPU 0. Needs `--features cuda`.
    Cuda,
}

/// A backend this build does not have.
#[derive(Debug, thiserror::Error)]
#[error(
    "this build has no `{0}` backend: build with `--features {0}` (README, \"GPU backends\"); \
     `--backend cpu` always works"
)]
pub struct NotBuilt(&'static str);

impl Backend {
    /// The name `--backend` takes.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Cpu => "cpu",
            Backend::Wgpu => "wgpu",
            Backend::Cuda => "cuda",
        }
    }

    /// The backend's device (not autodiff), or why this build cannot give it. Opening a GPU
    /// device is lazy: a missing driver shows at the first tensor.
    pub fn device(self) -> Result<Device, NotBuilt> {
        match self {
            Backend::Cpu => Ok(Device::flex()),
            #[cfg(feature = "wgpu")]
            Backend::Wgpu => Ok(Device::wgpu(burn::tensor::DeviceKind::DefaultDevice)),
            #[cfg(feature = "cuda")]
            Backend::Cuda => Ok(Device::cuda(0)),
            #[allow(unreachable_patterns)] // with both GPU features every arm above matches
            other => Err(NotBuilt(other.name())),
        }
    }
}

static CHOSEN: AtomicU8 = AtomicU8::new(0);

/// Chooses the backend of every network this process builds from now on (the binaries'
/// `--backend`), if this build has it.
pub fn set_backend(backend: Backend) -> Result<(), NotBuilt> {
    backend.device()?;
    CHOSEN.store(backend as u8, Ordering::Relaxed);
    Ok(())
}

/// The backend [`set_backend`] chose: [`Backend::Cpu`] unless it chose another.
pub fn backend() -> Backend {
    match CHOSEN.load(Ordering::Relaxed) {
        1 => Backend::Wgpu,
        2 => Backend::Cuda,
        _ => Backend::Cpu,
    }
}

/// The chosen backend's device.
pub fn device() -> Device {
    backend()
        .device()
        .expect("set_backend accepts only the backends this build has")
}
