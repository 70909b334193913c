//! Observer-form anti-windup for a strictly proper controller (Åström and Rundqwist 1989):
//!
//! ```text
//! x+ = Ad x + Bd e + L (sat(y) - y),    y = C x
//! ```
//!
//! While the output is not saturated the correction is zero and the controller is exactly the
//! synthesised one. While it is, the state runs as an observer of the *applied* output with the
//! error dynamics `Ad - L C`, which `L` makes stable, instead of as the open-loop controller:
//! shoal's outer controller is not itself stable (three slow unstable pairs at +0.017 to
//! +0.019 rad/s, from the weights' near-integrators), so without it a turn at the rate limit
//! winds it up until it drives the vehicle backwards.
//!
//! `L` is the steady Kalman gain of `(Ad, C)` with unit covariances, from the filter Riccati
//! equation `P = Ad P Ad' - Ad P C' (C P C' + I)^-1 C P Ad' + I`, solved by the structured
//! doubling algorithm (quadratic convergence; a fixed-point iteration needs 1e5 steps here
//! because one controller mode, unobservable from y, sits at |z| = 0.9999).

use nalgebra::DMatrix;

/// Doubling steps before giving up: each doubles the horizon, 2^60 steps is far beyond any
/// mode this close to the unit circle.
const MAX_DOUBLINGS: usize = 60;

/// The observer gain `L = Ad P C' (C P C' + I)^-1`, or why there is none.
pub fn observer_gain(ad: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<DMatrix<f64>, String> {
    let n = ad.nrows();
    let eye = DMatrix::<f64>::identity(n, n);
    // The filter equation is the control equation of (Ad', C').
    let (mut a, mut g, mut h) = (ad.transpose(), c.transpose() * c, eye.clone());
    for _ in 0..MAX_DOUBLINGS {
        let w = (&eye + &g * &h)
            .lu()
            .try_inverse()
            .ok_or("singular I + G H in the doubling")?;
        let wa = &w * &a;
        let h_next = &h + a.transpose() * &h * &wa;
        let g_next = &g + &a * &w * &g * a.transpose();
        a = &a * &wa;
        let change = (&h_next - &h).abs().max();
        h = h_next;
        g = g_next;
        if !h.iter().all(|v| v.is_finite()) {
            return Err("the Riccati iteration diverged: (Ad, C) is not detectable".into());
        }
        if change <= 1e-12 * h.abs().max() {
            let p = h;
            let s = c * &p * c.transpose() + DMatrix::identity(c.nrows(), c.nrows());
            let s_inv = s.lu().try_inverse().ok_or("singular C P C' + I")?;
            return Ok(ad * p * c.transpose() * s_inv);
        }
    }
    Err(format!(
        "the Riccati iteration did not converge in {MAX_DOUBLINGS} doublings"
    ))
}
