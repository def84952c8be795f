//! Busch et al.'s "trajectory completion at prediction time": the share of the robot's trajectory (timewise)
//! the subject had seen when pressing the button, 100 (1 − (T_robot − T_subject) / T_robot) percent.

use crate::error::{Error, Result};

/// 100 (1 − (T_robot − T_subject) / T_robot), in percent.
///
/// Values above 100 mean the subject pressed after the robot had finished (allowed, not clipped).
///
/// # Errors
/// `t_robot` not finite and > 0; `t_subject` not finite and ≥ 0.
pub fn trajectory_completion(t_robot: f64, t_subject: f64) -> Result<f64> {
    if !(t_robot.is_finite() && t_robot > 0.0) {
        return Err(Error::InvalidValue {
            field: "t_robot",
            value: t_robot.to_string(),
            reason: "must be finite and > 0",
        });
    }
    if !(t_subject.is_finite() && t_subject >= 0.0) {
        return Err(Error::InvalidValue {
            field: "t_subject",
            value: t_subject.to_string(),
            reason: "must be finite and >= 0",
        });
    }
    Ok(100.0 * (1.0 - (t_robot - t_subject) / t_robot))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn busch_formula() {
        // Busch Exp. A: T_robot ≈ 7 s, prediction at 3.5 s ⇒ 50 %
        assert_relative_eq!(
            trajectory_completion(7.0, 3.5).unwrap(),
            50.0,
            epsilon = 1e-12
        );
        assert_relative_eq!(
            trajectory_completion(4.0, 2.8).unwrap(),
            70.0,
            epsilon = 1e-12
        );
        assert_eq!(trajectory_completion(5.0, 0.0).unwrap(), 0.0);
        assert_relative_eq!(
            trajectory_completion(5.0, 6.0).unwrap(),
            120.0,
            epsilon = 1e-12
        );
    }

    #[test]
    fn bad_inputs() {
        assert!(matches!(
            trajectory_completion(0.0, 1.0),
            Err(Error::InvalidValue {
                field: "t_robot",
                ..
            })
        ));
        assert!(matches!(
            trajectory_completion(f64::NAN, 1.0),
            Err(Error::InvalidValue {
                field: "t_robot",
                ..
            })
        ));
        assert!(matches!(
            trajectory_completion(1.0, -0.1),
            Err(Error::InvalidValue {
                field: "t_subject",
                ..
            })
        ));
        assert!(matches!(
            trajectory_completion(1.0, f64::INFINITY),
            Err(Error::InvalidValue {
                field: "t_subject",
                ..
            })
        ));
    }
}
