//! Simulated participants: busch-study's observer models (Dragan's posterior with a path memory,
//! learning-only, drift-diffusion) answer a watch-and-predict trial, so that the analysis has a
//! known answer to be checked against — offline here, and through the real page in busch-web's
//! browser tests.
//!
//! A trial is shown to the observer as the page shows it: the frames from the trial's first
//! shown frame to the last, at the study's control period, the TCP of each frame (forward
//! kinematics of the recorded joint angles), the cubes' start positions as the goals, and the
//! robot "pressing" (lifting) its cube at the end of the motion. The cubes move between rollouts,
//! so each trial gets a fresh observer for its own goals: the memory models do not learn across
//! trials here.

use busch_study::{ObserverParams, Trial, new_observer};

use crate::analysis::ParticipantTrials;
use crate::design::Design;
use crate::error::{Error, Result};
use crate::schedule::PlannedTrial;
use crate::session::{Answer, WatchSession};
use crate::stimuli::StimulusSet;

/// The Dragan-posterior observer with nothing else: no memory, no noise, so its answer to a
/// motion is a function of the path (commit when the leading posterior reaches `threshold`,
/// press `reaction_time` later; if it never commits, the robot's cube one reaction time after the
/// motion ends). Perceives every `dt` seconds.
pub fn dragan_posterior_observer(beta: f64, dt: f64) -> ObserverParams {
    ObserverParams {
        beta,
        noise: 0.0,
        memory_trust: 0.0,
        frame_dt: dt,
        ..ObserverParams::default()
    }
}

/// The observer's answer to trial `index` planned as `plan` (offline).
///
/// # Errors
/// A stimulus the set does not hold, or the observer's own errors (bad parameters).
pub fn observer_answer(
    params: &ObserverParams,
    set: &StimulusSet,
    index: usize,
    plan: &PlannedTrial,
) -> Result<Answer> {
    let s = set.get(&plan.stimulus).ok_or_else(|| Error::Answer {
        field: "trial",
        reason: format!("stimulus {} is not in the stimuli", plan.stimulus),
    })?;
    let tcp = &s.tcp[plan.start_frame.min(s.tcp.len())..];
    let times: Vec<f64> = (0..tcp.len()).map(|k| k as f64 * s.dt).collect();
    let mut p = params.clone();
    p.seed = params
        .seed
        .wrapping_add(index as u64)
        .wrapping_mul(0x9E37_79B9_7F4A_7C15);
    let mut obs = new_observer(&p, &s.goals)?;
    let t_end = times.last().copied().unwrap_or(0.0);
    let r = obs.evaluate(&Trial {
        index: 0,
        times: &times,
        tcp,
        t_robot: t_end,
        robot_button: s.lifted,
    })?;
    Ok(Answer {
        trial: index,
        choice: r.pressed,
        t_press: r.t_subject,
    })
}

/// The whole session of participant `participant` answered by the observer `params` (offline):
/// what a simulated participant driving the page should store.
pub fn simulate_session(
    design: &Design,
    set: &StimulusSet,
    participant: u64,
    params: &ObserverParams,
) -> Result<WatchSession> {
    let mut s = WatchSession::new(design, set, participant)?;
    while let Some((i, plan)) = s.next_trial() {
        let plan = plan.clone();
        let a = observer_answer(params, set, i, &plan)?;
        s.answer(set, &a)?;
        if s.screened_out(design) {
            break;
        }
    }
    Ok(s)
}

/// `n` simulated participants (indices `0..n`, ids `sim000`, `sim001`, …), each answering its own
/// session with the observer `params` (its noise seed offset by the participant index).
pub fn simulate_participants(
    design: &Design,
    set: &StimulusSet,
    n: usize,
    params: &ObserverParams,
) -> Result<Vec<ParticipantTrials>> {
    (0..n)
        .map(|p| {
            let mut obs = params.clone();
            obs.seed = params.seed.wrapping_add((p as u64) << 32);
            Ok(ParticipantTrials {
                participant: format!("sim{p:03}"),
                records: simulate_session(design, set, p as u64, &obs)?.records,
            })
        })
        .collect()
}
