//! What a robot link sunk into the table does ([`TableContact`], [`TableContactConfig`]) and the
//! check the step runs at its end ([`TablePenetration`]: the deepest link beyond the tolerance).

use rapier3d::parry::bounding_volume::BoundingVolume;
use rapier3d::parry::query;
use serde::{Deserialize, Serialize};

use super::TwoBlockEnv;
use crate::error::{Error, Result};
use crate::physics::to_pose;

/// What the task does when a robot link sinks into the table (the arm is kinematic, so it
/// can).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[serde(rename_all = "snake_case")]
pub enum TableContact {
    /// Nothing (not even checked; what the studies ran with until 2026-12-15).
    Ignore,
    /// Report the deepest penetration in
    /// [`StepInfo::table_penetration`](super::StepInfo::table_penetration); the episode goes on.
    Report,
    /// Report it, and end the episode as a failure
    /// ([`StepInfo::failure`](super::StepInfo::failure), `done`, no success). The default.
    #[default]
    EndEpisode,
}

/// Link–table penetration handling.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct TableContactConfig {
    /// What to do (default [`TableContact::EndEpisode`]).
    pub mode: TableContact,
    /// Penetration depths up to this are contact, not penetration (m).
    pub tolerance: f64,
}

impl Default for TableContactConfig {
    fn default() -> Self {
        Self {
            mode: TableContact::EndEpisode,
            tolerance: 1e-3,
        }
    }
}

impl TableContactConfig {
    /// `true` for [`TableContactConfig::default`].
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Checks every field, naming the bad one.
    pub fn validate(&self) -> Result<()> {
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return Err(Error::InvalidConfig {
                field: "table_contact.tolerance",
                reason: format!("must be finite and ≥ 0, got {}", self.tolerance),
            });
        }
        Ok(())
    }
}

/// A robot link sunk into the table.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct TablePenetration {
    /// The link (the deepest one, if several).
    pub link: String,
    /// Penetration depth (m, > [`TableContactConfig::tolerance`]).
    pub depth: f64,
}

impl TwoBlockEnv {
    /// The deepest link–table penetration beyond the tolerance at the current configuration.
    pub(super) fn table_penetration(&mut self) -> Option<TablePenetration> {
        let (q, w) = (self.q, self.finger);
        self.tree_fk(&q, w);
        let tol = self.cfg.table_contact.tolerance;
        let (table_pose, table_shape) = &self.table;
        let table_box = table_shape.compute_aabb(table_pose);
        let mut worst: Option<(usize, f64)> = None;
        for ac in &self.arm_colliders {
            let pose = to_pose(&(self.root * self.poses[ac.link] * ac.local));
            if !ac.shape.compute_aabb(&pose).intersects(&table_box) {
                continue;
            }
            let contact = query::contact(table_pose, &**table_shape, &pose, &*ac.shape, 0.0);
            if let Ok(Some(c)) = contact {
                let depth = -(c.dist as f64);
                if depth > tol && worst.is_none_or(|(_, d)| depth > d) {
                    worst = Some((ac.link, depth));
                }
            }
        }
        worst.map(|(link, depth)| TablePenetration {
            link: self.arm.tree().link_names()[link].clone(),
            depth,
        })
    }
}
