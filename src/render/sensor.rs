//! The sensor models: what every renderer applies after drawing (a per-frame brightness
//! gain and per-pixel noise) and the compass's errors, seeded so that replays are identical.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::scene::CompassParams;
use crate::scene::view::RenderWorld;

/// Applies the per-frame sensor effects (brightness gain, pixel noise) of `world`, seeded
/// by the episode seed and frame index so that replays are identical.
pub fn apply_sensor(world: &RenderWorld, seed: u64, index: u64, pixels: &mut [u8]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2.
        return unsafe { apply_sensor_avx2(world, seed, index, pixels) };
    }
    apply_sensor_any(world, seed, index, pixels)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn apply_sensor_avx2(world: &RenderWorld, seed: u64, index: u64, pixels: &mut [u8]) {
    apply_sensor_any(world, seed, index, pixels)
}

/// [`apply_sensor`] for any CPU: the same operations compile to SIMD under AVX2.
#[inline(always)]
pub(super) fn apply_sensor_any(world: &RenderWorld, seed: u64, index: u64, pixels: &mut [u8]) {
    if world.brightness <= 0.0 && world.noise <= 0.0 {
        return;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let gain = if world.brightness > 0.0 {
        1.0 + rng.random_range(-world.brightness..=world.brightness)
    } else {
        1.0
    };
    if world.noise <= 0.0 {
        pixels
            .iter_mut()
            .for_each(|p| *p = round_to_byte(*p as f32 * gain));
        return;
    }
    // Each pixel adds a sum of four uniforms, close to Gaussian, cheap and deterministic:
    // rand's `random::<f32>()` of four words in turn (a word's top 24 bits over 2²⁴). The
    // words are drawn a chunk at a time (rand's `fill`: the same words in the same order), so
    // that the arithmetic vectorizes.
    const CHUNK: usize = 64;
    let unit = |word: u32| (word >> 8) as f32 * (1.0 / 16_777_216.0);
    let mut words = [0u32; 4 * CHUNK];
    for chunk in pixels.chunks_mut(CHUNK) {
        let words = &mut words[..4 * chunk.len()];
        rng.fill(words);
        for (p, w) in chunk.iter_mut().zip(words.chunks_exact(4)) {
            let u = unit(w[0]) + unit(w[1]) + unit(w[2]) + unit(w[3]) - 2.0;
            *p = round_to_byte(*p as f32 * gain + u * world.noise * 3f32.sqrt());
        }
    }
}

/// `v.round().clamp(0.0, 255.0) as u8` exactly (NaN gives 0), without the C library's
/// `roundf` (a call per pixel where the CPU has no SSE4.1), so that it vectorizes.
#[inline(always)]
pub fn round_to_byte(v: f32) -> u8 {
    // `max` and `min` drop a NaN.
    #[expect(
        clippy::manual_clamp,
        reason = "clamp keeps a NaN; max and min drop it"
    )]
    let v = v.max(0.0).min(256.0);
    // SAFETY: 0 ≤ v ≤ 256. (A checked cast would not vectorize.)
    let whole: i32 = unsafe { v.to_int_unchecked() };
    (whole + (v - whole as f32 >= 0.5) as i32).min(255) as u8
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
    fn bytes_round_as_the_standard_library_rounds() {
        let mut values = vec![
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -0.0,
            0.5,
            255.5,
            1e30,
        ];
        for k in -20..=600 {
            let x = k as f32 * 0.5;
            values.extend([x, x.next_down(), x.next_up()]);
        }
        values.extend((0..20_000).map(|i| i as f32 * 0.013 - 3.0));
        for v in values {
            assert_eq!(round_to_byte(v), v.round().clamp(0.0, 255.0) as u8, "{v:e}");
        }
    }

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
