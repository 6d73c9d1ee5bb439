//! Segment–segment closest points, shared by the monitor, the loss taxonomy and the metrics.
use nalgebra::Vector3;

/// The closest points of two segments p1→q1 and p2→q2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentClosest {
    /// Distance between the closest points, metres (infinite when not finite).
    pub distance_m: f64,
    /// Parameter of the closest point on the first segment, in [0, 1].
    pub s: f64,
    /// Parameter of the closest point on the second segment, in [0, 1].
    pub t: f64,
    /// The segments are (near) parallel or one is a point: the closest pair is not unique
    /// and `s`, `t` are one choice among many.
    pub degenerate: bool,
}

/// Closest points of segments p1→q1 and p2→q2 (Ericson, Real-Time Collision Detection
/// §5.1.9), robust to degenerate (point) segments.
pub fn segment_segment_closest(
    p1: &Vector3<f64>,
    q1: &Vector3<f64>,
    p2: &Vector3<f64>,
    q2: &Vector3<f64>,
) -> SegmentClosest {
    const EPS: f64 = 1e-18;
    let d1 = q1 - p1;
    let d2 = q2 - p2;
    let r = p1 - p2;
    let a = d1.norm_squared();
    let e = d2.norm_squared();
    let f = d2.dot(&r);
    let (s, t);
    let mut degenerate = false;
    if a <= EPS && e <= EPS {
        return SegmentClosest {
            distance_m: finite_or_inf(r.norm()),
            s: 0.0,
            t: 0.0,
            degenerate: true,
        };
    }
    if a <= EPS {
        degenerate = true;
        s = 0.0;
        t = (f / e).clamp(0.0, 1.0);
    } else {
        let c = d1.dot(&r);
        if e <= EPS {
            degenerate = true;
            t = 0.0;
            s = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let mut s0 = if denom > EPS * a * e {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                degenerate = true;
                0.0
            };
            let mut t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t0 = 0.0;
                s0 = (-c / a).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t0 = 1.0;
                s0 = ((b - c) / a).clamp(0.0, 1.0);
            }
            s = s0;
            t = t0;
        }
    }
    let c1 = p1 + d1 * s;
    let c2 = p2 + d2 * t;
    SegmentClosest {
        distance_m: finite_or_inf((c1 - c2).norm()),
        s,
        t,
        degenerate,
    }
}

fn finite_or_inf(d: f64) -> f64 {
    if d.is_finite() {
        d
    } else {
        f64::INFINITY
    }
}

/// Closest distance between segments p1→q1 and p2→q2 ([`segment_segment_closest`]).
pub fn segment_segment_distance(
    p1: &Vector3<f64>,
    q1: &Vector3<f64>,
    p2: &Vector3<f64>,
    q2: &Vector3<f64>,
) -> f64 {
    segment_segment_closest(p1, q1, p2, q2).distance_m
}

/// [`segment_segment_distance`] on plain arrays (for crates without nalgebra).
pub fn segment_segment_distance_arrays(
    p1: [f64; 3],
    q1: [f64; 3],
    p2: [f64; 3],
    q2: [f64; 3],
) -> f64 {
    segment_segment_distance(&p1.into(), &q1.into(), &p2.into(), &q2.into())
}
