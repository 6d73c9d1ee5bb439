//! How a drone's velocity follows its command over one tick. Public so a planner can predict
//! its own closed loop with exactly the world's integrator.
use nalgebra::Vector3;

use crate::scenario::Dynamics;

/// Integrates one tick of `dt_s` from velocity `v_mps` toward command `cmd_mps`; returns the
/// velocity at the end of the tick and the displacement over it, metres. Motion within the
/// tick is treated as the straight segment of that displacement (the separation checks use
/// the same segment).
///
/// - `Ideal`: the velocity is the command at once; displacement `cmd·dt`.
/// - `FirstOrderLag`: the exact step of `v̇ = (cmd − v)/τ`, `v' = cmd + (v − cmd)·e^(−dt/τ)`,
///   with the change limited to `accel_limit·dt` when a limit is set; displacement by the
///   trapezoid `(v + v')/2·dt`. `|v'| ≤ max(|v|, |cmd|)`, so the speed limit holds.
pub fn integrate(
    dynamics: &Dynamics,
    dt_s: f64,
    v_mps: Vector3<f64>,
    cmd_mps: Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    match *dynamics {
        Dynamics::Ideal => (cmd_mps, cmd_mps * dt_s),
        Dynamics::FirstOrderLag {
            time_constant_s,
            accel_limit_mps2,
        } => {
            let decay = (-dt_s / time_constant_s).exp();
            let mut dv = (cmd_mps - v_mps) * (1.0 - decay);
            if let Some(a) = accel_limit_mps2 {
                let max_dv = a * dt_s;
                let n = dv.norm();
                if n > max_dv && n > 0.0 {
                    dv *= max_dv / n;
                }
            }
            let v_new = v_mps + dv;
            (v_new, (v_mps + v_new) * (0.5 * dt_s))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ideal_follows_at_once() {
        let c = Vector3::new(1.0, -2.0, 0.5);
        let (v, d) = integrate(&Dynamics::Ideal, 0.1, Vector3::zeros(), c);
        assert_eq!(v, c);
        assert_eq!(d, c * 0.1);
    }

    #[test]
    fn lag_matches_the_exponential_step() {
        let dynamics = Dynamics::FirstOrderLag {
            time_constant_s: 0.5,
            accel_limit_mps2: None,
        };
        let c = Vector3::new(2.0, 0.0, 0.0);
        let (v, d) = integrate(&dynamics, 0.1, Vector3::zeros(), c);
        let want = 2.0 * (1.0 - (-0.2f64).exp());
        assert!((v.x - want).abs() < 1e-15);
        assert!((d.x - 0.5 * want * 0.1).abs() < 1e-15);
        // Converges to the command.
        let mut v = Vector3::zeros();
        for _ in 0..200 {
            v = integrate(&dynamics, 0.1, v, c).0;
        }
        assert!((v - c).norm() < 1e-12);
    }

    #[test]
    fn accel_limit_caps_the_change() {
        let dynamics = Dynamics::FirstOrderLag {
            time_constant_s: 0.05,
            accel_limit_mps2: Some(4.0),
        };
        let (v, _) = integrate(
            &dynamics,
            0.1,
            Vector3::zeros(),
            Vector3::new(0.0, 2.0, 0.0),
        );
        assert!((v.norm() - 0.4).abs() < 1e-12);
    }
}
