//! One obstacle as a parry3d-f64 solid, with the point and segment distances the field
//! builds on. The only module that converts between nalgebra and parry's glam types.
use nalgebra::Vector3;
use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::{Ball, Cuboid, Cylinder};

use swarm_protocol::model::Obstacle;

use crate::line::{closest_on_segment, golden_minimum};

#[derive(Debug, Clone)]
pub(crate) enum Solid {
    Ball(Ball),
    Cuboid(Cuboid),
    Cylinder(Cylinder),
}

#[derive(Debug, Clone)]
pub(crate) struct Entry {
    pub(crate) solid: Solid,
    pub(crate) pose: Pose,
    pub(crate) aabb_min_m: Vector3<f64>,
    pub(crate) aabb_max_m: Vector3<f64>,
    /// Bounding sphere (centre, radius): a cheap exact lower bound for segment queries.
    pub(crate) bound_centre_m: Vector3<f64>,
    pub(crate) bound_radius_m: f64,
}

fn to_glam(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

fn to_na(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// A size that parry accepts: finite and ≥ 0 (parry's `Cylinder::new` asserts on it).
/// Scenario validation refuses bad sizes before this; here they only must not panic.
fn size(x: f64) -> f64 {
    if x.is_finite() && x > 0.0 {
        x
    } else {
        0.0
    }
}

pub(crate) fn entry(o: &Obstacle) -> Entry {
    let (solid, centre, half) = match *o {
        Obstacle::Sphere { centre_m, radius_m } => {
            let r = size(radius_m);
            (Solid::Ball(Ball::new(r)), centre_m, [r, r, r])
        }
        Obstacle::Box {
            centre_m,
            half_extents_m: h,
        } => {
            let h = [size(h[0]), size(h[1]), size(h[2])];
            (
                Solid::Cuboid(Cuboid::new(Vector::new(h[0], h[1], h[2]))),
                centre_m,
                h,
            )
        }
        Obstacle::Cylinder {
            base_m,
            radius_m,
            height_m,
        } => {
            let (r, hh) = (size(radius_m), size(height_m) / 2.0);
            let centre = [base_m[0], base_m[1], base_m[2] + hh];
            (Solid::Cylinder(Cylinder::new(hh, r)), centre, [r, r, hh])
        }
    };
    let c = Vector3::from(centre);
    let h = Vector3::from(half);
    let pose = match solid {
        // parry's cylinder axis is local Y; +π/2 about X turns it to world Z.
        Solid::Cylinder(_) => Pose::new(
            to_glam(&c),
            Vector::new(std::f64::consts::FRAC_PI_2, 0.0, 0.0),
        ),
        _ => Pose::from_translation(to_glam(&c)),
    };
    Entry {
        solid,
        pose,
        aabb_min_m: c - h,
        aabb_max_m: c + h,
        bound_centre_m: c,
        bound_radius_m: match *o {
            Obstacle::Sphere { .. } => half[0],
            _ => h.norm(),
        },
    }
}

impl Entry {
    pub(crate) fn project(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let g = to_glam(p);
        let proj = match &self.solid {
            Solid::Ball(s) => s.project_point(&self.pose, g, true),
            Solid::Cuboid(s) => s.project_point(&self.pose, g, true),
            Solid::Cylinder(s) => s.project_point(&self.pose, g, true),
        };
        if proj.is_inside {
            (0.0, *p)
        } else {
            let q = to_na(proj.point);
            ((p - q).norm(), q)
        }
    }

    pub(crate) fn distance(&self, p: &Vector3<f64>) -> f64 {
        self.project(p).0
    }

    /// Exact lower bound on the distance from segment a→b to this obstacle: the largest of
    /// the bounding sphere's distance, the gap between the segment's box and the obstacle's,
    /// and for a cylinder [`Entry::cylinder_lower_bound`]. Less a nanometre, so rounding never
    /// makes it exceed the computed distance (and a query skips only obstacles that cannot
    /// change its result).
    pub(crate) fn segment_lower_bound(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
        let (_, q) = closest_on_segment(a, b, &self.bound_centre_m);
        let sphere = (q - self.bound_centre_m).norm() - self.bound_radius_m;
        let gap2 = self.box_gap2(&a.inf(b), &a.sup(b));
        let solid = match &self.solid {
            Solid::Cylinder(c) => self.cylinder_lower_bound(c.radius, a, b),
            _ => 0.0,
        };
        (sphere.max(gap2.sqrt()).max(solid) - 1e-9).max(0.0)
    }

    /// A vertical cylinder's distance from a point is √((ρ − r)₊² + z_gap₊²) (ρ: from the
    /// axis): with the smallest ρ along the segment (a closed form in the plane) and the
    /// smallest height gap, a lower bound that is the distance itself when the heights
    /// overlap (trees from the ground to the ceiling), where the box's gap is off by up to
    /// 0.41 r at the corners.
    fn cylinder_lower_bound(&self, radius_m: f64, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
        let c = &self.bound_centre_m;
        let (ax, ay) = (a.x - c.x, a.y - c.y);
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let len2 = dx * dx + dy * dy;
        let t = if len2 > 0.0 {
            (-(ax * dx + ay * dy) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (px, py) = (ax + t * dx, ay + t * dy);
        let radial = ((px * px + py * py).sqrt() - radius_m).max(0.0);
        let z_gap = (self.aabb_min_m.z - a.z.max(b.z))
            .max(a.z.min(b.z) - self.aabb_max_m.z)
            .max(0.0);
        (radial * radial + z_gap * z_gap).sqrt()
    }

    /// The squared gap between the box lo..hi and the obstacle's box (0 when they overlap).
    pub(crate) fn box_gap2(&self, lo: &Vector3<f64>, hi: &Vector3<f64>) -> f64 {
        crate::boxes::box_gap2(&self.aabb_min_m, &self.aabb_max_m, lo, hi)
    }

    pub(crate) fn aabb_overlaps(&self, lo: &Vector3<f64>, hi: &Vector3<f64>) -> bool {
        (0..3).all(|i| lo[i] <= self.aabb_max_m[i] && hi[i] >= self.aabb_min_m[i])
    }

    /// Minimises the distance along a→b. With `stop_below`, returns early as soon as a
    /// probe is closer than it (the value returned then is only an upper bound).
    pub(crate) fn segment_min(
        &self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        stop_below: f64,
    ) -> (f64, f64) {
        let d = b - a;
        let f = |t: f64| self.distance(&(a + d * t));
        if d.norm_squared() == 0.0 {
            return (0.0, f(0.0));
        }
        if let Solid::Ball(ball) = &self.solid {
            // Closed form: the nearest segment point to the centre.
            let (t, q) = closest_on_segment(a, b, &self.bound_centre_m);
            return (t, ((q - self.bound_centre_m).norm() - ball.radius).max(0.0));
        }
        golden_minimum(f, stop_below)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A seeded stream of uniforms in [0, 1).
    fn uniforms(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// The bound never exceeds the computed segment distance (a query skips an obstacle on
    /// it), for every solid, above, beside and through them; and for a cylinder the segment
    /// passes beside, it is the distance to within a nanometre and rounding (it replaced a
    /// box gap off by up to 0.41 r).
    #[test]
    fn the_segment_bound_is_below_the_distance_and_tight_beside_cylinders() {
        let mut rnd = uniforms(31);
        let mut beside = 0;
        for round in 0..20_000 {
            let c = [rnd() * 10.0, rnd() * 10.0, rnd() * 4.0];
            let o = match round % 3 {
                0 => Obstacle::Cylinder {
                    base_m: c,
                    radius_m: 0.1 + rnd(),
                    height_m: 0.5 + rnd() * 8.0,
                },
                1 => Obstacle::Sphere {
                    centre_m: c,
                    radius_m: 0.1 + rnd(),
                },
                _ => Obstacle::Box {
                    centre_m: c,
                    half_extents_m: [0.1 + rnd(), 0.1 + rnd(), 0.1 + rnd()],
                },
            };
            let e = entry(&o);
            let a = Vector3::new(rnd() * 14.0 - 2.0, rnd() * 14.0 - 2.0, rnd() * 14.0 - 2.0);
            let step = if round % 2 == 0 { 0.3 } else { 4.0 };
            let b = a + Vector3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * step;
            let bound = e.segment_lower_bound(&a, &b);
            let (_, d) = e.segment_min(&a, &b, f64::NEG_INFINITY);
            assert!(
                bound <= d,
                "{o:?} {a:?}→{b:?}: bound {bound} > distance {d}"
            );
            let heights_overlap = (e.aabb_min_m.z..=e.aabb_max_m.z).contains(&a.z)
                && (e.aabb_min_m.z..=e.aabb_max_m.z).contains(&b.z);
            if matches!(o, Obstacle::Cylinder { .. }) && heights_overlap && d > 0.0 {
                assert!(d - bound < 2e-9, "{o:?} {a:?}→{b:?}: {bound} vs {d}");
                beside += 1;
            }
        }
        assert!(beside > 100, "{beside} segments beside a cylinder");
    }
}
