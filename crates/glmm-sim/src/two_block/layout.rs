//! Where the cubes of an N-cube scene go: [`CubeLayout`] (the count, the [`Placement`] rule and
//! the minimum spacing) and the checks that the cubes fit, before anything runs. Without a
//! layout the scene is the default two cubes at
//! [`TwoBlockConfig::cube_xy`](super::TwoBlockConfig::cube_xy).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::obs::check_cube_count;

/// The rule that gives the nominal cube centres (world x, y, before the placement noise). Cube 0
/// is always on the robot's left (+y), the last on its right, as red and green are today.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Placement {
    /// A row along y at `x`, centred on y = 0, neighbours `spacing` apart: cube `k` of `n` at
    /// `y = ((n − 1)/2 − k) · spacing`. Two cubes at spacing 0.2 are the default scene's
    /// `cube_xy`, bit for bit.
    Row {
        /// The row's x (m, world).
        x: f64,
        /// Distance between neighbours (m).
        spacing: f64,
    },
    /// An arc of `radius` about `center`, spanning `span` radians symmetric about +x (facing away
    /// from the robot when `center` is the robot base): cube `k` of `n` at angle
    /// `span/2 − k · span/(n − 1)`.
    Arc {
        /// Arc radius (m).
        radius: f64,
        /// Arc centre x, y (m, world).
        center: [f64; 2],
        /// Angle from the first cube to the last (rad, in (0, 2π)).
        span: f64,
    },
}

/// An N-cube scene: how many cubes and where
/// ([`TwoBlockConfig::layout`](super::TwoBlockConfig::layout)).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct CubeLayout {
    /// Number of cubes, 2 ..= 5 ([`MAX_CUBES`](crate::MAX_CUBES)).
    pub n_cubes: usize,
    /// The nominal centres.
    pub placement: Placement,
    /// Least distance between any two cube centres with the placement noise at its worst (m);
    /// at least the cube's footprint diagonal, `2√2 · cube_half_size`.
    pub min_spacing: f64,
}

impl Default for CubeLayout {
    /// Three cubes in a row at x = 0, 0.2 m apart, at least 0.1 m apart with the noise.
    fn default() -> Self {
        Self {
            n_cubes: 3,
            placement: Placement::Row {
                x: 0.0,
                spacing: 0.2,
            },
            min_spacing: 0.1,
        }
    }
}

impl CubeLayout {
    /// The nominal centres (world x, y), cube 0 first. Call [`Self::validate`] first (a count
    /// outside 2 ..= 5 gives what the formula gives).
    pub fn nominal_xy(&self) -> Vec<[f64; 2]> {
        let n = self.n_cubes;
        (0..n)
            .map(|k| match self.placement {
                Placement::Row { x, spacing } => {
                    let half = (n - 1) as f64 / 2.0;
                    [x, (half - k as f64) * spacing]
                }
                Placement::Arc {
                    radius,
                    center,
                    span,
                } => {
                    let a = span / 2.0 - k as f64 * span / (n - 1) as f64;
                    [center[0] + radius * a.cos(), center[1] + radius * a.sin()]
                }
            })
            .collect()
    }

    /// Checks the layout on a table of `table_size` (centred on x = y = 0) with cubes of
    /// `cube_half_size`, placement noise `placement_noise` (uniform half-range in x and y) and
    /// yaw noise `yaw_noise`: the count ([`Error::CubeCount`]), the rule's numbers, and that the
    /// cubes fit ([`Error::PlacementDoesNotFit`]): every pair of centres at least `min_spacing`
    /// apart and every footprint on the table, with the noise at its worst.
    pub fn validate(
        &self,
        table_size: [f64; 2],
        cube_half_size: f64,
        placement_noise: f64,
        yaw_noise: f64,
    ) -> Result<()> {
        let bad = |field: &'static str, reason: String| Err(Error::InvalidConfig { field, reason });
        check_cube_count("layout.n_cubes", self.n_cubes)?;
        match self.placement {
            Placement::Row { x, spacing } => {
                if !x.is_finite() {
                    return bad("layout.placement.x", format!("must be finite, got {x}"));
                }
                if !(spacing.is_finite() && spacing > 0.0) {
                    return bad(
                        "layout.placement.spacing",
                        format!("must be finite and > 0, got {spacing}"),
                    );
                }
            }
            Placement::Arc {
                radius,
                center,
                span,
            } => {
                if !(radius.is_finite() && radius > 0.0) {
                    return bad(
                        "layout.placement.radius",
                        format!("must be finite and > 0, got {radius}"),
                    );
                }
                if !center.iter().all(|v| v.is_finite()) {
                    return bad(
                        "layout.placement.center",
                        format!("must be finite, got {center:?}"),
                    );
                }
                if !(span.is_finite() && span > 0.0 && span < std::f64::consts::TAU) {
                    return bad(
                        "layout.placement.span",
                        format!("must be in (0, 2π) rad, got {span}"),
                    );
                }
            }
        }
        let footprint_diagonal = 2.0 * std::f64::consts::SQRT_2 * cube_half_size;
        if !(self.min_spacing.is_finite() && self.min_spacing >= footprint_diagonal) {
            return bad(
                "layout.min_spacing",
                format!(
                    "must be ≥ the cube's footprint diagonal 2√2·cube_half_size = \
                     {footprint_diagonal} m, got {}",
                    self.min_spacing
                ),
            );
        }
        let xy = self.nominal_xy();
        let r = placement_noise;
        // Worst case of two centres' distance: each moves by up to r in x and in y, so along the
        // pair's direction u their distance shrinks by at most 2r(|u_x| + |u_y|).
        let mut closest = f64::INFINITY;
        for (i, a) in xy.iter().enumerate() {
            for b in &xy[i + 1..] {
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                let d = dx.hypot(dy);
                let worst = if d > 0.0 {
                    d - 2.0 * r * (dx.abs() + dy.abs()) / d
                } else {
                    0.0
                };
                closest = closest.min(worst);
            }
        }
        if closest < self.min_spacing {
            return Err(Error::PlacementDoesNotFit {
                field: "layout.placement",
                n_cubes: self.n_cubes,
                what: "the closest pair of cube centres with the placement noise at its worst \
                       (needs layout.min_spacing)",
                needed_m: self.min_spacing,
                available_m: closest,
            });
        }
        // A footprint reaches h from its centre along x and y, h·√2 once it may turn.
        let reach = if yaw_noise > 0.0 {
            cube_half_size * std::f64::consts::SQRT_2
        } else {
            cube_half_size
        };
        for (axis, what) in [
            (0, "half the table's size along x (table_size[0] / 2)"),
            (1, "half the table's size along y (table_size[1] / 2)"),
        ] {
            let needed = xy
                .iter()
                .map(|c| c[axis].abs() + r + reach)
                .fold(0.0, f64::max);
            let available = table_size[axis] / 2.0;
            if needed > available {
                return Err(Error::PlacementDoesNotFit {
                    field: "table_size",
                    n_cubes: self.n_cubes,
                    what,
                    needed_m: needed,
                    available_m: available,
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(n: usize, spacing: f64) -> CubeLayout {
        CubeLayout {
            n_cubes: n,
            placement: Placement::Row { x: 0.0, spacing },
            ..Default::default()
        }
    }

    #[test]
    fn a_two_cube_row_at_0_2_is_the_default_cube_xy_bitwise() {
        let xy = row(2, 0.2).nominal_xy();
        let legacy = super::super::TwoBlockConfig::default().cube_xy;
        for k in 0..2 {
            for a in 0..2 {
                assert_eq!(
                    xy[k][a].to_bits(),
                    legacy[k][a].to_bits(),
                    "cube {k} axis {a}"
                );
            }
        }
    }

    #[test]
    fn rows_and_arcs_put_cube_0_on_the_left_evenly_spaced() {
        for n in 2..=5 {
            let xy = row(n, 0.15).nominal_xy();
            assert_eq!(xy.len(), n);
            for k in 1..n {
                approx::assert_relative_eq!(xy[k - 1][1] - xy[k][1], 0.15, epsilon = 1e-12);
                assert_eq!(xy[k][0], 0.0);
            }
            approx::assert_relative_eq!(xy[0][1], -xy[n - 1][1], epsilon = 1e-12);
            let arc = CubeLayout {
                n_cubes: n,
                placement: Placement::Arc {
                    radius: 0.9,
                    center: [-0.56, 0.0],
                    span: 0.8,
                },
                ..Default::default()
            };
            let xy = arc.nominal_xy();
            assert!(xy[0][1] > 0.0 && xy[n - 1][1] < 0.0);
            for c in &xy {
                approx::assert_relative_eq!((c[0] + 0.56).hypot(c[1]), 0.9, epsilon = 1e-12);
            }
            arc.validate([0.8, 0.8], 0.02, 0.02, 0.0).unwrap();
        }
    }

    #[test]
    fn counts_outside_2_to_5_are_refused_naming_the_field_and_range() {
        for n in [0, 1, 6, 100] {
            let e = row(n, 0.1)
                .validate([0.8, 0.8], 0.02, 0.02, 0.0)
                .unwrap_err();
            assert!(
                matches!(
                    e,
                    Error::CubeCount { field: "layout.n_cubes", min: 2, max: 5, found } if found == n
                ),
                "{e}"
            );
            let msg = e.to_string();
            assert!(
                msg.contains("layout.n_cubes") && msg.contains(&n.to_string()),
                "{msg}"
            );
        }
    }

    #[test]
    fn a_row_too_tight_for_the_noise_is_refused_with_the_distances() {
        // 0.1 m apart, ±0.02 m noise: the closest pair can be 0.06 m apart < 0.08.
        let l = CubeLayout {
            min_spacing: 0.08,
            ..row(3, 0.1)
        };
        match l.validate([0.8, 0.8], 0.02, 0.02, 0.0) {
            Err(Error::PlacementDoesNotFit {
                field: "layout.placement",
                n_cubes: 3,
                needed_m,
                available_m,
                ..
            }) => {
                assert_eq!(needed_m, 0.08);
                approx::assert_relative_eq!(available_m, 0.06, epsilon = 1e-12);
            }
            other => panic!("{other:?}"),
        }
        // Without noise it fits.
        l.validate([0.8, 0.8], 0.02, 0.0, 0.0).unwrap();
    }

    #[test]
    fn a_row_wider_than_the_table_is_refused_with_the_distances() {
        // Five cubes 0.2 m apart reach 0.4 + 0.02 + 0.02 m from the centre; half the table is 0.4.
        match row(5, 0.2).validate([0.8, 0.8], 0.02, 0.02, 0.0) {
            Err(Error::PlacementDoesNotFit {
                field: "table_size",
                n_cubes: 5,
                needed_m,
                available_m,
                ..
            }) => {
                approx::assert_relative_eq!(needed_m, 0.44, epsilon = 1e-12);
                assert_eq!(available_m, 0.4);
            }
            other => panic!("{other:?}"),
        }
        row(5, 0.2).validate([0.8, 1.0], 0.02, 0.02, 0.0).unwrap();
        row(5, 0.15).validate([0.8, 0.8], 0.02, 0.02, 0.1).unwrap();
    }

    #[test]
    fn bad_numbers_are_refused_naming_the_field() {
        let field = |l: CubeLayout| match l.validate([0.8, 0.8], 0.02, 0.02, 0.0) {
            Err(Error::InvalidConfig { field, .. }) => field,
            other => panic!("{other:?}"),
        };
        assert_eq!(field(row(3, 0.0)), "layout.placement.spacing");
        assert_eq!(field(row(3, f64::NAN)), "layout.placement.spacing");
        assert_eq!(
            field(CubeLayout {
                min_spacing: 0.05,
                ..row(3, 0.2)
            }),
            "layout.min_spacing"
        );
        assert_eq!(
            field(CubeLayout {
                placement: Placement::Arc {
                    radius: 0.5,
                    center: [0.0, 0.0],
                    span: 7.0
                },
                ..row(3, 0.2)
            }),
            "layout.placement.span"
        );
    }

    #[test]
    fn layouts_round_trip_through_json() {
        let l = CubeLayout {
            n_cubes: 4,
            placement: Placement::Arc {
                radius: 0.6,
                center: [-0.56, 0.0],
                span: 0.9,
            },
            min_spacing: 0.1,
        };
        let json = serde_json::to_string(&l).unwrap();
        assert!(json.contains(r#""kind":"arc""#), "{json}");
        assert_eq!(serde_json::from_str::<CubeLayout>(&json).unwrap(), l);
        assert!(
            serde_json::from_str::<CubeLayout>(
                r#"{"placement":{"kind":"row","x":0,"spacing":0.2,"bogus":1}}"#
            )
            .is_err()
        );
    }
}
