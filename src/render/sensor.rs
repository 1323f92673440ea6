//! The sensor models: what every renderer applies after drawing (a per-frame brightness
//! gain and per-pixel noise) and the compass's errors, seeded so that replays are identical.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::scene::CompassParams;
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

/// What the compass reads at decision `tick` of the episode with `seed` when the true
/// heading is `heading` (radians): the heading plus the bias plus Gaussian noise (Box–Muller
/// from a stream of its own). Exactly `heading` when both errors are zero.
pub fn compass_reading(compass: &CompassParams, heading: f32, seed: u64, tick: u64) -> f32 {
    if compass.bias_deg == 0.0 && compass.noise_deg == 0.0 {
        return heading;
    }
    let noise = if compass.noise_deg > 0.0 {
        let mut rng = ChaCha8Rng::seed_from_u64(
            seed ^ 0xC0A5_5000_0000_0000 ^ tick.wrapping_mul(0x9E37_79B9_7F4A_7C15),
        );
        let (u1, u2): (f64, f64) = (1.0 - rng.random::<f64>(), rng.random::<f64>());
        let normal = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
        normal as f32 * compass.noise_deg
    } else {
        0.0
    };
    heading + (compass.bias_deg + noise).to_radians()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_exact_compass_reads_the_heading_and_a_noisy_one_has_its_spread() {
        let exact = CompassParams::default();
        assert_eq!(
            compass_reading(&exact, 0.3, 1, 2).to_bits(),
            0.3f32.to_bits()
        );
        let noisy = CompassParams {
            bias_deg: 5.0,
            noise_deg: 2.0,
        };
        let errors: Vec<f64> = (0..4000)
            .map(|t| (compass_reading(&noisy, 0.0, 9, t) as f64).to_degrees())
            .collect();
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let sd =
            (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / errors.len() as f64).sqrt();
        assert!((mean - 5.0).abs() < 0.15, "bias {mean}");
        assert!((sd - 2.0).abs() < 0.15, "spread {sd}");
        assert_eq!(
            compass_reading(&noisy, 0.0, 9, 3),
            compass_reading(&noisy, 0.0, 9, 3),
            "seeded"
        );
    }
}
