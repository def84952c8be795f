//! The open-loop queue of a policy that plans a window and executes its first T_a actions: the
//! one implementation behind [`super::Policy::act`] of the GLMM, VAE and diffusion policies.

use std::collections::VecDeque;

use crate::error::{Result, invalid_input};

/// The actions of the current plan still to execute.
#[derive(Clone, Debug)]
pub(crate) struct ActionQueue {
    actions: VecDeque<Vec<f64>>,
    /// The policy's name in the error of an empty plan.
    policy: &'static str,
}

impl ActionQueue {
    /// An empty queue of the policy `policy` (named in errors).
    pub(crate) fn new(policy: &'static str) -> Self {
        Self {
            actions: VecDeque::new(),
            policy,
        }
    }

    /// Forgets the queued actions (episode start).
    pub(crate) fn clear(&mut self) {
        self.actions.clear();
    }

    /// Whether a new plan is needed.
    pub(crate) fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// Queues the actions of a new plan.
    pub(crate) fn refill(&mut self, actions: impl IntoIterator<Item = Vec<f64>>) {
        self.actions.extend(actions);
    }

    /// The next action; an error if the plan held none.
    pub(crate) fn pop(&mut self) -> Result<Vec<f64>> {
        self.actions
            .pop_front()
            .ok_or_else(|| invalid_input(self.policy, "empty plan"))
    }
}

/// The first `n` actions (each `action_dim` wide, as f64) of a flattened window.
pub(crate) fn first_actions<T: Copy + Into<f64>>(
    window: &[T],
    action_dim: usize,
    n: usize,
) -> Vec<Vec<f64>> {
    window
        .chunks_exact(action_dim)
        .take(n)
        .map(|a| a.iter().map(|&v| v.into()).collect())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn queue_pops_in_order_and_names_the_policy_when_empty() {
        let mut q = ActionQueue::new("test_policy");
        assert!(q.is_empty());
        q.refill(first_actions(&[1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0], 2, 2));
        assert_eq!(q.pop().unwrap(), vec![1.0, 2.0]);
        assert_eq!(q.pop().unwrap(), vec![3.0, 4.0]);
        match q.pop() {
            Err(crate::Error::InvalidInput { what, reason }) => {
                assert_eq!(
                    (what.as_str(), reason.as_str()),
                    ("test_policy", "empty plan")
                );
            }
            other => panic!("expected InvalidInput, got {other:?}"),
        }
        q.refill(first_actions(&[7.0f64, 8.0], 2, 1));
        q.clear();
        assert!(q.is_empty());
    }
}
