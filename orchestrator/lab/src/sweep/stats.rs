//! 95 % intervals for the sweep's tables and figures: Wilson's score interval for rates
//! (success), Student's t interval for means (the runs of a group are independent seeds).

/// z for a two-sided 95 % interval.
const Z95: f64 = 1.959_963_984_540_054;

/// t quantiles (0.975) for 1 … 30 degrees of freedom.
const T975: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
    2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
    2.052, 2.048, 2.045, 2.042,
];

/// The 0.975 quantile of Student's t with `df` degrees of freedom (beyond 30: the
/// Cornish-Fisher expansion around z, within 0.003 of the exact value).
pub fn t975(df: usize) -> f64 {
    match df {
        0 => f64::INFINITY,
        1..=30 => T975[df - 1],
        _ => {
            let d = df as f64;
            Z95 + (Z95.powi(3) + Z95) / (4.0 * d)
                + (5.0 * Z95.powi(5) + 16.0 * Z95.powi(3) + 3.0 * Z95) / (96.0 * d * d)
        }
    }
}

/// Wilson's 95 % score interval of `successes` out of `n` (None for n = 0).
pub fn wilson(successes: usize, n: usize) -> Option<(f64, f64)> {
    if n == 0 {
        return None;
    }
    let (k, n) = (successes as f64, n as f64);
    let p = k / n;
    let z2 = Z95 * Z95;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = Z95 / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    Some(((centre - half).max(0.0), (centre + half).min(1.0)))
}

/// A mean with its 95 % t interval half-width (None with fewer than two values) and n.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Estimate {
    /// Mean.
    pub mean: f64,
    /// Half-width of the 95 % interval.
    pub half: Option<f64>,
    /// Values.
    pub n: usize,
}

impl Estimate {
    /// The mean of `v` and its t interval (None for no values).
    pub fn of(v: &[f64]) -> Option<Estimate> {
        if v.is_empty() {
            return None;
        }
        let n = v.len();
        let mean = v.iter().sum::<f64>() / n as f64;
        let half = (n > 1).then(|| {
            let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            t975(n - 1) * (var / n as f64).sqrt()
        });
        Some(Estimate { mean, half, n })
    }

    /// `mean ± half` with `d` decimals (`mean` alone for one value).
    pub fn text(&self, d: usize) -> String {
        match self.half {
            Some(h) => format!("{:.d$} ± {:.d$}", self.mean, h),
            None => format!("{:.d$}", self.mean),
        }
    }

    /// `mean ± half` with at least `sig` significant digits of the mean (its decimals;
    /// whole numbers from `10^(sig-1)` up): `0.43 ± 0.05`, not `0 ± 0`.
    pub fn text_sig(&self, sig: u32) -> String {
        self.text(sig_decimals(self.mean, sig))
    }

    /// The interval (the mean itself for one value).
    pub fn bounds(&self) -> (f64, f64) {
        let h = self.half.unwrap_or(0.0);
        (self.mean - h, self.mean + h)
    }

    /// The interval clipped to the quantity's physical range `[lo, hi]` (a count or a
    /// distance is never below 0, a share never above 1): the t interval is symmetric and
    /// can reach past a bound with few runs or skewed data.
    pub fn bounds_within(&self, lo: f64, hi: f64) -> (f64, f64) {
        let (a, b) = self.bounds();
        (a.clamp(lo, hi), b.clamp(lo, hi))
    }
}

/// Decimals that show `v` with `sig` significant digits (0 from `10^(sig-1)` up, at most 6;
/// 0 for 0 and non-finite values).
pub fn sig_decimals(v: f64, sig: u32) -> usize {
    let a = v.abs();
    if a == 0.0 || !a.is_finite() {
        return 0;
    }
    let magnitude = a.log10().floor() as i32;
    (sig as i32 - 1 - magnitude).clamp(0, 6) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intervals_match_textbook_values() {
        // Wilson, 8 of 10: [0.490, 0.943] (Newcombe 1998's method 3).
        let (lo, hi) = wilson(8, 10).expect("n > 0");
        assert!(
            (lo - 0.4902).abs() < 1e-3 && (hi - 0.9433).abs() < 1e-3,
            "{lo} {hi}"
        );
        let (lo, hi) = wilson(0, 5).expect("n > 0");
        assert!(lo == 0.0 && (hi - 0.4345).abs() < 1e-3, "{hi}");
        assert_eq!(wilson(0, 0), None);
        // t: 1, 2, 3 → mean 2, sd 1, half = 4.303 / sqrt(3).
        let e = Estimate::of(&[1.0, 2.0, 3.0]).expect("values");
        assert!((e.mean - 2.0).abs() < 1e-12);
        assert!((e.half.expect("n > 1") - 4.303 / 3f64.sqrt()).abs() < 1e-9);
        assert_eq!(e.text(2), "2.00 ± 2.48");
        assert_eq!(Estimate::of(&[5.0]).expect("one").half, None);
        assert!((t975(60) - 2.000).abs() < 0.003 && (t975(31) - 2.040).abs() < 0.003);
    }

    #[test]
    fn sub_microsecond_means_keep_two_significant_digits() {
        assert_eq!(sig_decimals(0.43, 2), 2);
        assert_eq!(sig_decimals(0.043, 2), 3);
        assert_eq!(sig_decimals(4.3, 2), 1);
        assert_eq!(sig_decimals(43.0, 2), 0);
        assert_eq!(sig_decimals(4321.0, 2), 0);
        assert_eq!(sig_decimals(0.0, 2), 0);
        assert_eq!(sig_decimals(f64::NAN, 2), 0);
        let e = Estimate::of(&[0.41, 0.45]).expect("values");
        assert_eq!(e.text_sig(2), "0.43 ± 0.25");
        assert_eq!(e.text(0), "0 ± 0", "what the table printed before");
        assert_eq!(Estimate::of(&[27.9]).expect("one").text_sig(2), "28");
        assert_eq!(Estimate::of(&[1.46]).expect("one").text_sig(2), "1.5");
    }

    #[test]
    fn intervals_are_clipped_at_physical_bounds() {
        // Losses 0, 0, 3: mean 1, the t interval reaches far below 0.
        let e = Estimate::of(&[0.0, 0.0, 3.0]).expect("values");
        let (lo, hi) = e.bounds();
        assert!(lo < 0.0, "{lo}");
        let (clo, chi) = e.bounds_within(0.0, f64::INFINITY);
        assert_eq!(clo, 0.0);
        assert_eq!(chi, hi);
        // A share: never above 1.
        let s = Estimate::of(&[1.0, 1.0, 0.2]).expect("values");
        assert!(s.bounds().1 > 1.0);
        assert_eq!(s.bounds_within(0.0, 1.0).1, 1.0);
        // An interval inside the bounds is unchanged.
        let m = Estimate::of(&[2.0, 2.2, 2.4]).expect("values");
        assert_eq!(m.bounds_within(0.0, f64::INFINITY), m.bounds());
    }
}
