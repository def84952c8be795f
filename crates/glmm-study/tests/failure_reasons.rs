//! Rollouts record why they failed: an arm driven into the table ends the episode as a
//! `table_penetration` failure (issue 12, item 4), an arm that hovers times out.

use glmm_sim::{TableContact, TableContactConfig, TwoBlockConfig, TwoBlockEnv};
use glmm_study::RolloutPolicy;
use glmm_study::{Failure, run_episode};

/// Always the same action.
struct Constant([f64; 4]);

impl RolloutPolicy for Constant {
    fn begin(&mut self, _commanded: usize, _seed: u64) -> glmm_study::Result<()> {
        Ok(())
    }
    fn act(&mut self, _obs: &[f64]) -> glmm_study::Result<Vec<f64>> {
        Ok(self.0.to_vec())
    }
}

fn env(mode: TableContact) -> TwoBlockEnv {
    TwoBlockEnv::new(TwoBlockConfig {
        // Let the TCP goal go below the table top, so the hand can reach into it.
        min_tcp_height: -0.03,
        table_contact: TableContactConfig {
            mode,
            ..Default::default()
        },
        horizon: 60,
        ..Default::default()
    })
    .unwrap()
}

#[test]
fn driving_into_the_table_is_a_table_penetration_failure() {
    let mut e = env(TableContact::EndEpisode);
    let r = run_episode(
        &mut e,
        &mut Constant([0.0, 0.0, -1.0, -1.0]),
        0,
        3,
        0,
        0,
        60,
    )
    .unwrap();
    assert!(!r.success);
    assert_eq!(r.failure, Some(Failure::TablePenetration));
    assert!(r.steps < 60, "ended early: {} steps", r.steps);
}

#[test]
fn without_the_table_check_the_same_motion_times_out() {
    let mut e = env(TableContact::Ignore);
    let r = run_episode(
        &mut e,
        &mut Constant([0.0, 0.0, -1.0, -1.0]),
        0,
        3,
        0,
        0,
        60,
    )
    .unwrap();
    assert!(!r.success);
    assert_eq!(r.failure, Some(Failure::Timeout));
    assert_eq!(r.steps, 60);
}

#[test]
fn hovering_above_the_table_times_out() {
    let mut e = env(TableContact::EndEpisode);
    let r = run_episode(&mut e, &mut Constant([0.0, 0.0, 0.0, -1.0]), 0, 3, 0, 0, 40).unwrap();
    assert_eq!(r.failure, Some(Failure::Timeout));
    assert_eq!(r.steps, 40);
}
