//! The report's SE(2) pose loss (eq. 7): dx^2 + dy^2 + r_g dtheta^2, dtheta wrapped to [-pi, pi].
use crate::pose::{wrap_angle, Pose2};

pub fn se2_loss(predicted: &Pose2, target: &Pose2, r_g: f64) -> f64 {
    let dtheta = wrap_angle(predicted.theta - target.theta);
    (predicted.x - target.x).powi(2) + (predicted.y - target.y).powi(2) + r_g * dtheta * dtheta
}

/// The mean of [`se2_loss`] over a batch (0 for an empty one).
pub fn se2_loss_mean(predicted: &[Pose2], target: &[Pose2], r_g: f64) -> f64 {
    assert_eq!(predicted.len(), target.len(), "batch sizes differ");
    if predicted.is_empty() {
        return 0.0;
    }
    predicted
        .iter()
        .zip(target)
        .map(|(p, t)| se2_loss(p, t, r_g))
        .sum::<f64>()
        / predicted.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn the_angle_term_is_wrapped_and_weighted_by_r_g() {
        let a = Pose2::new(0.0, 0.0, PI - 0.1);
        let b = Pose2::new(0.03, 0.04, -PI + 0.1);
        let l = se2_loss(&a, &b, 0.5);
        assert!((l - (0.0025 + 0.5 * 0.04)).abs() < 1e-12, "{l}");
        assert_eq!(se2_loss(&b, &b, 0.5), 0.0);
        assert!((se2_loss_mean(&[a, b], &[b, b], 0.5) - l / 2.0).abs() < 1e-15);
    }
}
