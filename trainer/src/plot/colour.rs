//! The diverging colour map of torques: blue for negative, red for positive,
//! light grey at zero (visible on a white page).

use plotters::style::RGBColor;

/// Control points of the map at s = −1, −0.5, 0, 0.5, 1: Moreland's
/// "cool to warm" diverging map (K. Moreland, *Diverging Color Maps for
/// Scientific Visualization*, 2009), rounded to 8-bit sRGB.
const STOPS: [(f64, [f64; 3]); 5] = [
    (-1.0, [59.0, 76.0, 192.0]),
    (-0.5, [141.0, 176.0, 254.0]),
    (0.0, [221.0, 221.0, 221.0]),
    (0.5, [244.0, 154.0, 123.0]),
    (1.0, [180.0, 4.0, 38.0]),
];

/// The colour of torque `tau` on a map from −`limit` (blue) through 0
/// (grey) to +`limit` (red); values beyond ±`limit` take the end colours,
/// and a non-finite value or limit gives the grey of zero.
pub fn diverging(tau: f64, limit: f64) -> RGBColor {
    let s = if limit.is_finite() && limit > 0.0 && tau.is_finite() {
        (tau / limit).clamp(-1.0, 1.0)
    } else {
        0.0
    };
    let k = STOPS
        .windows(2)
        .position(|w| s <= w[1].0)
        .unwrap_or(STOPS.len() - 2);
    let ((s0, c0), (s1, c1)) = (STOPS[k], STOPS[k + 1]);
    let f = (s - s0) / (s1 - s0);
    let ch = |i: usize| (c0[i] + f * (c1[i] - c0[i])).round().clamp(0.0, 255.0) as u8;
    RGBColor(ch(0), ch(1), ch(2))
}

/// The symmetric limit of the colour map for a flight's torques: 1 (the
/// bound of a policy's τ = tanh a), or the largest |τ| if that is larger.
pub fn torque_limit(taus: impl IntoIterator<Item = f64>) -> f64 {
    taus.into_iter()
        .filter(|t| t.is_finite())
        .fold(1.0f64, |m, t| m.max(t.abs()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_centre_and_clamping() {
        assert_eq!(diverging(-1.0, 1.0), RGBColor(59, 76, 192));
        assert_eq!(diverging(0.0, 1.0), RGBColor(221, 221, 221));
        assert_eq!(diverging(1.0, 1.0), RGBColor(180, 4, 38));
        assert_eq!(diverging(5.0, 1.0), diverging(1.0, 1.0));
        assert_eq!(diverging(-0.25, 0.5), RGBColor(141, 176, 254));
        assert_eq!(diverging(f64::NAN, 1.0), diverging(0.0, 1.0));
        // Negative torques are bluer than red, positive redder than blue.
        for t in [0.1, 0.4, 0.9] {
            let (n, p) = (diverging(-t, 1.0), diverging(t, 1.0));
            assert!(n.2 > n.0 && p.0 > p.2, "{t}: {n:?} {p:?}");
        }
        assert_eq!(torque_limit([0.3, -0.8]), 1.0);
        assert_eq!(torque_limit([0.3, -1.5, f64::NAN]), 1.5);
    }
}
