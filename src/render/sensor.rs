//! The sensor model every renderer applies after drawing: a per-frame brightness gain and
//! per-pixel noise, seeded so that replays are identical.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::scene::view::RenderWorld;

/// Applies the per-frame sensor effects (brightness gain, pixel noise) of `world`, seeded
/// by the episode seed and frame index so that replays are identical.
pub fn apply_sensor(world: &RenderWorld, seed: u64, index: u64, pixels: &mut [u8]) {
    if world.brightness <= 0.0 && world.noise <= 0.0 {
        return;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let gain = if world.brightness > 0.0 {
        1.0 + rng.random_range(-world.brightness..=world.brightness)
    } else {
        1.0
    };
    for p in pixels {
        let mut v = *p as f32 * gain;
        if world.noise > 0.0 {
            // Sum of uniforms: close to Gaussian, cheap and deterministic.
            let u: f32 = (0..4).map(|_| rng.random::<f32>()).sum::<f32>() - 2.0;
            v += u * world.noise * 3f32.sqrt();
        }
        *p = v.round().clamp(0.0, 255.0) as u8;
    }
}
