//! The run digest: a SHA-256 over every tick's positions, bit for bit. Two runs with the same
//! digest flew identically; the determinism tests and `swarm replay` compare it.
use sha2::{Digest, Sha256};

/// Running SHA-256 of (tick, positions) in tick order.
#[derive(Debug, Clone, Default)]
pub struct RunDigest {
    hasher: Sha256,
}

impl RunDigest {
    /// An empty digest.
    pub fn new() -> Self {
        RunDigest {
            hasher: Sha256::new(),
        }
    }

    /// Absorbs one tick: the tick as little-endian bytes, then every coordinate's bit pattern
    /// (`f64::to_bits`, little-endian), drones in id order.
    pub fn absorb_tick(&mut self, tick: u64, positions_m: &[[f64; 3]]) {
        self.hasher.update(tick.to_le_bytes());
        for p in positions_m {
            for c in p {
                self.hasher.update(c.to_bits().to_le_bytes());
            }
        }
    }

    /// The digest so far as lowercase hex (64 characters); absorbing can continue.
    pub fn hex(&self) -> String {
        let bytes = self.hasher.clone().finalize();
        let mut out = String::with_capacity(64);
        for b in bytes {
            out.push(char::from(HEX[usize::from(b >> 4)]));
            out.push(char::from(HEX[usize::from(b & 0xf)]));
        }
        out
    }
}

const HEX: &[u8; 16] = b"0123456789abcdef";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_digest_is_sha256_of_nothing() {
        assert_eq!(
            RunDigest::new().hex(),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
    }

    #[test]
    fn layout_is_tick_then_coordinate_bits() {
        let mut d = RunDigest::new();
        d.absorb_tick(7, &[[1.0, -2.5, 0.0]]);
        let mut h = Sha256::new();
        h.update(7u64.to_le_bytes());
        for c in [1.0f64, -2.5, 0.0] {
            h.update(c.to_bits().to_le_bytes());
        }
        let want: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(d.hex(), want);
        // hex() does not consume: absorbing more changes the digest.
        let before = d.hex();
        d.absorb_tick(8, &[]);
        assert_ne!(d.hex(), before);
    }

    #[test]
    fn negative_zero_differs_from_zero() {
        let mut a = RunDigest::new();
        a.absorb_tick(0, &[[0.0, 0.0, 0.0]]);
        let mut b = RunDigest::new();
        b.absorb_tick(0, &[[-0.0, 0.0, 0.0]]);
        assert_ne!(a.hex(), b.hex());
    }
}
