//! Arena containment: the arena's box (walls, ground, ceiling) is solid. A drone whose step
//! would take its centre out of the box is held on the boundary, its outward velocity
//! component zeroed; touching the boundary is a contact, counted once per episode.
use nalgebra::Vector3;

use crate::scenario::Arena;

/// The faces of the arena box, by axis and side (min, max).
const FACES: [[&str; 2]; 3] = [
    ["x_min", "x_max"],
    ["y_min", "y_max"],
    ["ground", "ceiling"],
];

/// Clamps `p` into `arena` and zeroes the outward components of `v`. Returns the first face
/// the drone was held at (None when it stayed inside: `p` and `v` are then untouched, bit
/// for bit, so containment changes nothing in a run that never reaches the boundary).
pub(super) fn contain(
    arena: &Arena,
    p: &mut Vector3<f64>,
    v: &mut Vector3<f64>,
) -> Option<&'static str> {
    let mut face = None;
    for axis in 0..3 {
        let (lo, hi) = (arena.min_m[axis], arena.max_m[axis]);
        // A NaN coordinate compares false both ways and is left to the separation checks.
        let side = if p[axis] < lo {
            p[axis] = lo;
            v[axis] = v[axis].max(0.0);
            0
        } else if p[axis] > hi {
            p[axis] = hi;
            v[axis] = v[axis].min(0.0);
            1
        } else {
            continue;
        };
        face.get_or_insert(FACES[axis][side]);
    }
    face
}
