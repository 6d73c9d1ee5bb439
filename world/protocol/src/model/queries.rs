//! Small queries on the model types: the arena's margins (walls, ground, ceiling) and obstacle
//! names. The obstacle distance queries live in `swarm-geometry`.
use nalgebra::Vector3;

use super::{Arena, Obstacle};

impl Arena {
    /// Signed clearance of `p` to the arena's walls, ground and ceiling, metres: the distance
    /// to the nearest face when inside, negative (the worst violation) when outside.
    pub fn clearance_m(&self, p: &Vector3<f64>) -> f64 {
        let mut c = f64::INFINITY;
        for i in 0..3 {
            c = c.min(p[i] - self.min_m[i]).min(self.max_m[i] - p[i]);
        }
        if p.iter().any(|x| x.is_nan()) {
            f64::NAN
        } else {
            c
        }
    }

    /// True when `p` is inside the arena with at least `margin_m` to every face (ground and
    /// ceiling included). False for non-finite points.
    pub fn contains_with_margin(&self, p: &Vector3<f64>, margin_m: f64) -> bool {
        self.clearance_m(p) >= margin_m
    }

    /// True when the whole segment a→b is inside with `margin_m` (the arena is convex, so
    /// checking the endpoints suffices).
    pub fn segment_inside_with_margin(
        &self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        margin_m: f64,
    ) -> bool {
        self.contains_with_margin(a, margin_m) && self.contains_with_margin(b, margin_m)
    }

    /// Size along x, y, z, metres.
    pub fn extent_m(&self) -> Vector3<f64> {
        Vector3::from(self.max_m) - Vector3::from(self.min_m)
    }
}

impl Obstacle {
    /// The kind as written in scenario files: `sphere`, `box` or `cylinder`.
    pub fn kind_name(&self) -> &'static str {
        match self {
            Obstacle::Sphere { .. } => "sphere",
            Obstacle::Box { .. } => "box",
            Obstacle::Cylinder { .. } => "cylinder",
        }
    }
}
