//! Informed sampling: the prolate spheroid of paths no longer than a length, and the
//! per-call random stream.
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The prolate spheroid `{S : ‖S − D‖ + ‖S − G‖ ≤ c}`: centre, rotation, radii.
pub(super) struct Spheroid {
    centre: Vector3<f64>,
    axes: [Vector3<f64>; 3],
}

impl Spheroid {
    pub(super) fn new(d: &Vector3<f64>, g: &Vector3<f64>, c: f64) -> Self {
        let dg = g - d;
        let f = dg.norm();
        let e1 = if f > 0.0 { dg / f } else { Vector3::x() };
        let e2 = crate::orca::antisymmetric_perpendicular(&e1);
        let e3 = e1.cross(&e2);
        let minor = (c * c - f * f).max(0.0).sqrt() / 2.0;
        Spheroid {
            centre: (d + g) / 2.0,
            axes: [e1 * (c / 2.0), e2 * minor, e3 * minor],
        }
    }

    pub(super) fn sample(&self, rng: &mut ChaCha8Rng) -> Vector3<f64> {
        let x = loop {
            let x = Vector3::new(
                rng.random_range(-1.0..=1.0),
                rng.random_range(-1.0..=1.0),
                rng.random_range(-1.0..=1.0),
            );
            if x.norm_squared() <= 1.0 {
                break x;
            }
        };
        self.centre + self.axes[0] * x.x + self.axes[1] * x.y + self.axes[2] * x.z
    }
}

/// The RNG of (seed, drone, tick): one independent ChaCha8 stream per call.
pub fn plan_rng(seed: u64, drone: u32, tick: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..12].copy_from_slice(&drone.to_le_bytes());
    key[12..20].copy_from_slice(&tick.to_le_bytes());
    key[20..32].copy_from_slice(b"one-bend-pln");
    ChaCha8Rng::from_seed(key)
}
