//! The guide point: what a linear tracking loop is given instead of a reference out of its reach.
//!
//! The loops (the Hippocampus body loop, the planar unicycle's) are linear designs for errors of
//! centimetres to about a metre. Given a reference metres away they saturate, overshoot at full
//! thrust and circle it (the body loop, issue 11) or leave the region their controller
//! interpolates and diverge (the unicycle, issue 15 F4). The guide follows the reference exactly
//! while it is within reach and otherwise moves towards it at a bounded speed, so the loop only
//! ever tracks a reference it was designed for, and a far one is reached driving.

/// One guide update over a period: the new guide and whether it is on the target. The guide is
/// the target itself when it is within `reach` [m] of the previous guide `prev` (always so
/// while tracking a reference that moves slower than the guide), otherwise `prev` moved `reach`
/// towards it.
pub fn approach<const N: usize>(
    prev: &[f64; N],
    target: &[f64; N],
    reach: f64,
) -> ([f64; N], bool) {
    let dist = prev
        .iter()
        .zip(target)
        .map(|(a, b)| (b - a) * (b - a))
        .sum::<f64>()
        .sqrt();
    if dist <= reach || !dist.is_finite() {
        (*target, true)
    } else {
        (
            std::array::from_fn(|i| prev[i] + (target[i] - prev[i]) * reach / dist),
            false,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_guide_is_the_target_within_reach_and_moves_reach_towards_it_beyond() {
        assert_eq!(approach(&[0.0, 0.0], &[0.3, 0.4], 0.5), ([0.3, 0.4], true));
        let (g, on) = approach(&[0.0, 0.0, 0.0], &[3.0, 0.0, 4.0], 0.5);
        assert!(!on);
        assert!((g[0] - 0.3).abs() < 1e-15 && g[1] == 0.0 && (g[2] - 0.4).abs() < 1e-15);
    }
}
