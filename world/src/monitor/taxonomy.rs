//! The loss taxonomy: what the two drones' first legs looked like at the onset of a
//! separation loss, which says which part of the paper's argument (Section VI) the loss
//! falls under.
//!
//! * `crossing`: the legs come within `r_min` and their closest points lie inside both legs,
//!   with the legs not parallel: seen along their common perpendicular the two legs cross.
//!   This is the case Section VI's visibility argument covers.
//! * `shared_bend`: both drones head for the same bend (the same gap, or both straight to
//!   the goal). The legs meet at the bend, and the proof leaves the merge to the velocity
//!   phase.
//! * `near_legs`: the legs pass within `r_min` without crossing (the closest point is an end
//!   of a leg, or the legs are parallel). Case 1 of the proof treats non-crossing legs as
//!   safe, which is false for `r_min > 0`.
//! * `apart`: the legs keep `r_min` apart; the loss comes from what the drones flew, not
//!   from where they planned to go.
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::segments::segment_segment_closest;

/// Two bends closer than this are the same bend (the planner reports a gap's or the goal's
/// point to the bit, but a sampled bend may differ by rounding).
pub const SAME_BEND_M: f64 = 1e-6;

/// Closest-point parameters this close to a leg's end count as the end.
const END_EPS: f64 = 1e-6;

/// The class of one separation loss.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LossClass {
    /// The first legs cross within `r_min` (covered by Section VI).
    Crossing,
    /// Both first legs end at the same bend.
    SharedBend,
    /// The first legs pass within `r_min` without crossing.
    NearLegs,
    /// The first legs keep `r_min` apart.
    Apart,
    /// One of the drones had no leg in the window (no command, not flying).
    NoLegs,
}

impl LossClass {
    /// Every class, in report order.
    pub const ALL: [LossClass; 5] = [
        LossClass::Crossing,
        LossClass::SharedBend,
        LossClass::NearLegs,
        LossClass::Apart,
        LossClass::NoLegs,
    ];

    /// The snake-case name used in `metrics.json` and `losses.csv`.
    pub fn name(self) -> &'static str {
        match self {
            LossClass::Crossing => "crossing",
            LossClass::SharedBend => "shared_bend",
            LossClass::NearLegs => "near_legs",
            LossClass::Apart => "apart",
            LossClass::NoLegs => "no_legs",
        }
    }

    /// The words a person reads in a run summary.
    pub fn label(self) -> &'static str {
        match self {
            LossClass::Crossing => "crossing",
            LossClass::SharedBend => "shared bend",
            LossClass::NearLegs => "near legs",
            LossClass::Apart => "apart",
            LossClass::NoLegs => "no legs",
        }
    }
}

/// Classifies the legs `D_a S_a` and `D_b S_b` of a pair at the onset of a loss.
pub fn classify_loss(
    a_from_m: &Vector3<f64>,
    a_bend_m: &Vector3<f64>,
    b_from_m: &Vector3<f64>,
    b_bend_m: &Vector3<f64>,
    r_min_m: f64,
) -> LossClass {
    if (a_bend_m - b_bend_m).norm() <= SAME_BEND_M {
        return LossClass::SharedBend;
    }
    let c = segment_segment_closest(a_from_m, a_bend_m, b_from_m, b_bend_m);
    if c.distance_m >= r_min_m || c.distance_m.is_nan() {
        return LossClass::Apart;
    }
    let inside = |x: f64| x > END_EPS && x < 1.0 - END_EPS;
    if !c.degenerate && inside(c.s) && inside(c.t) {
        LossClass::Crossing
    } else {
        LossClass::NearLegs
    }
}

/// [`classify_loss`] on plain arrays (for crates without nalgebra).
pub fn classify_loss_arrays(
    a: ([f64; 3], [f64; 3]),
    b: ([f64; 3], [f64; 3]),
    r_min_m: f64,
) -> LossClass {
    classify_loss(&a.0.into(), &a.1.into(), &b.0.into(), &b.1.into(), r_min_m)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    #[test]
    fn each_class_from_its_geometry() {
        let r = 0.5;
        // Two legs crossing in the plane z = 5 (an X).
        let c = classify_loss(
            &v(0.0, 0.0, 5.0),
            &v(4.0, 4.0, 5.0),
            &v(0.0, 4.0, 5.0),
            &v(4.0, 0.0, 5.0),
            r,
        );
        assert_eq!(c, LossClass::Crossing);
        // An X with 0.3 m between the legs in z still crosses within r_min.
        let c = classify_loss(
            &v(0.0, 0.0, 5.0),
            &v(4.0, 4.0, 5.0),
            &v(0.0, 4.0, 5.3),
            &v(4.0, 0.0, 5.3),
            r,
        );
        assert_eq!(c, LossClass::Crossing);
        // Both to the same bend, from far apart.
        let g = v(50.0, 15.0, 5.0);
        let c = classify_loss(&v(0.0, 0.0, 5.0), &g, &v(0.0, 30.0, 5.0), &g, r);
        assert_eq!(c, LossClass::SharedBend);
        // Co-directional legs ending at bends 0.34 m apart: near, not crossing.
        let c = classify_loss(
            &v(2.0, 10.5, 2.0),
            &v(20.0, 12.0, 5.0),
            &v(2.0, 10.5, 4.0),
            &v(20.0, 12.0, 5.34),
            r,
        );
        assert_eq!(c, LossClass::NearLegs);
        // Parallel legs 0.3 m apart: near (no unique closest point).
        let c = classify_loss(
            &v(0.0, 0.0, 0.0),
            &v(10.0, 0.0, 0.0),
            &v(0.0, 0.3, 0.0),
            &v(10.0, 0.3, 0.0),
            r,
        );
        assert_eq!(c, LossClass::NearLegs);
        // Legs 2 m apart.
        let c = classify_loss(
            &v(0.0, 0.0, 0.0),
            &v(10.0, 0.0, 0.0),
            &v(0.0, 2.0, 0.0),
            &v(10.0, 2.0, 0.0),
            r,
        );
        assert_eq!(c, LossClass::Apart);
        // An X whose legs are 0.6 m apart in z: apart.
        let c = classify_loss(
            &v(0.0, 0.0, 5.0),
            &v(4.0, 4.0, 5.0),
            &v(0.0, 4.0, 5.6),
            &v(4.0, 0.0, 5.6),
            r,
        );
        assert_eq!(c, LossClass::Apart);
    }

    #[test]
    fn a_leg_ending_on_the_other_is_near_not_crossing() {
        // A T: b's leg ends on a's leg, the closest point is b's end.
        let c = classify_loss(
            &v(0.0, 0.0, 0.0),
            &v(10.0, 0.0, 0.0),
            &v(5.0, 5.0, 0.0),
            &v(5.0, 0.2, 0.0),
            0.5,
        );
        assert_eq!(c, LossClass::NearLegs);
    }
}
