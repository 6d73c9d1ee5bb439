//! The obstacles' bounding boxes sorted along x, for the field's cheap lower bound of a
//! segment's clearance: a scan outward from the segment's x span stops once the gap along x
//! alone cannot beat the nearest box so far. The result is the minimum over every box, bit
//! for bit (a box is skipped only when its gap cannot be below the minimum).
use nalgebra::Vector3;

/// The squared gap between the boxes min..max and lo..hi (0 when they overlap): the one
/// box gap of the field (`Entry`'s bound and this scan), so their bits agree.
#[inline(always)]
pub(crate) fn box_gap2(
    min_m: &Vector3<f64>,
    max_m: &Vector3<f64>,
    lo: &Vector3<f64>,
    hi: &Vector3<f64>,
) -> f64 {
    let mut gap2 = 0.0;
    for i in 0..3 {
        let g = (min_m[i] - hi[i]).max(lo[i] - max_m[i]).max(0.0);
        gap2 += g * g;
    }
    gap2
}

/// One obstacle's box.
#[derive(Debug, Clone, Copy)]
struct Aabb {
    min_m: Vector3<f64>,
    max_m: Vector3<f64>,
}

impl Aabb {
    #[inline(always)]
    fn gap2(&self, lo: &Vector3<f64>, hi: &Vector3<f64>) -> f64 {
        box_gap2(&self.min_m, &self.max_m, lo, hi)
    }
}

/// Margin of the backward scan's bound, metres: it is computed from the lowest x and the
/// widest box, so rounding may put it a few ulps above the exact gap.
const ROUNDING_M: f64 = 1e-9;

/// The boxes by their lowest x.
#[derive(Debug, Clone, Default)]
pub(crate) struct BoxesAlongX {
    boxes: Vec<Aabb>,
    /// The largest x extent of a box.
    widest_x_m: f64,
    /// False when a box is not finite: then every box is looked at.
    ordered: bool,
}

impl BoxesAlongX {
    pub(crate) fn new(boxes: impl Iterator<Item = (Vector3<f64>, Vector3<f64>)>) -> Self {
        let mut boxes: Vec<Aabb> = boxes.map(|(min_m, max_m)| Aabb { min_m, max_m }).collect();
        let ordered = boxes
            .iter()
            .all(|b| b.min_m.iter().chain(b.max_m.iter()).all(|v| v.is_finite()));
        boxes.sort_by(|a, b| a.min_m[0].total_cmp(&b.min_m[0]));
        let widest_x_m = boxes
            .iter()
            .map(|b| b.max_m[0] - b.min_m[0])
            .fold(0.0, f64::max);
        BoxesAlongX {
            boxes,
            widest_x_m,
            ordered,
        }
    }

    /// The smallest squared gap between the box lo..hi and an obstacle's box (+inf without
    /// obstacles): the minimum over every box.
    pub(crate) fn nearest_gap2(&self, lo: &Vector3<f64>, hi: &Vector3<f64>) -> f64 {
        if !self.ordered {
            return self
                .boxes
                .iter()
                .map(|b| b.gap2(lo, hi))
                .fold(f64::INFINITY, f64::min);
        }
        // Boxes from `split` on start beyond hi.x: their gap along x is min.x − hi.x, which
        // grows along the list. Those before start at or below hi.x: their gap along x is at
        // least lo.x − (min.x + widest), which grows toward the list's start.
        let split = self.boxes.partition_point(|b| b.min_m[0] <= hi.x);
        let mut best = f64::INFINITY;
        for b in &self.boxes[split..] {
            // The same subtraction as the gap's first term: the same bits.
            let gx = b.min_m[0] - hi.x;
            if gx * gx >= best {
                break;
            }
            best = best.min(b.gap2(lo, hi));
        }
        for b in self.boxes[..split].iter().rev() {
            let gx = lo.x - b.min_m[0] - self.widest_x_m - ROUNDING_M;
            if gx > 0.0 && gx * gx >= best {
                break;
            }
            best = best.min(b.gap2(lo, hi));
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the minimum over every box, bit for bit: boxes of mixed widths, queries
    /// inside, beside and far from them, points and long segments.
    #[test]
    fn the_scan_gives_the_minimum_over_every_box() {
        let mut s = 5u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for round in 0..300 {
            let n = round % 40;
            let raw: Vec<(Vector3<f64>, Vector3<f64>)> = (0..n)
                .map(|_| {
                    let c = Vector3::new(rnd() * 60.0 - 10.0, rnd() * 60.0, rnd() * 8.0);
                    let h = Vector3::new(0.1 + rnd() * 3.0, 0.1 + rnd(), 0.1 + rnd() * 4.0);
                    (c - h, c + h)
                })
                .collect();
            let boxes = BoxesAlongX::new(raw.iter().copied());
            for _ in 0..50 {
                let a = Vector3::new(rnd() * 80.0 - 20.0, rnd() * 60.0, rnd() * 10.0);
                let step = if rnd() < 0.5 { 0.3 } else { 8.0 };
                let b = a + Vector3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * step;
                let (lo, hi) = (a.inf(&b), a.sup(&b));
                let want = boxes
                    .boxes
                    .iter()
                    .map(|x| x.gap2(&lo, &hi))
                    .fold(f64::INFINITY, f64::min);
                let got = boxes.nearest_gap2(&lo, &hi);
                assert_eq!(got.to_bits(), want.to_bits(), "round {round}: {a:?}→{b:?}");
            }
        }
    }
}
