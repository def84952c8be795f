//! The demo-set analysis: Eq. 8 per demo ([`eq8_scores`]), the one per-mode statistics type
//! ([`ModeStats`], used by `make_demos`' report and the GLMM study's `summary.json`), the top
//! fraction by Eq. 8 ([`top_fraction`]) and the printed report ([`DemoReport`]).

use std::collections::BTreeMap;

use glmm_metrics::{distance_legibility, start_term};
use legible_stats::{HistogramBin, histogram};
use robomimic::Demo;
use serde::{Deserialize, Serialize};

use crate::error::Result;

/// Eq. 8 legibility of each demo: its `robot0_eef_pos` path against the cube positions of its
/// first observation (`cubeA_pos`, `cubeB_pos`), g* = its `target` ([`Demo::eq8_episode`]).
pub fn eq8_scores(demos: &[Demo]) -> Result<Vec<f64>> {
    demos
        .iter()
        .map(|d| {
            let e = d.eq8_episode()?;
            Ok(distance_legibility(&e.path, &e.goals, e.target)?)
        })
        .collect()
}

/// The raw Eq. 8 start term of each demo (`glmm_metrics::start_term`: d(s_1, g≠g*) · H_n,
/// the score of a path of the same length that never left its start).
pub fn start_terms(demos: &[Demo]) -> Result<Vec<f64>> {
    demos
        .iter()
        .map(|d| {
            let e = d.eq8_episode()?;
            Ok(start_term(&e.path, &e.goals, e.target))
        })
        .collect()
}

/// Eq. 8 statistics of the demos of one approach mode, on the scale of the scores given (raw
/// for `make_demos`' report, normalised in the GLMM study's `summary.json`).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ModeStats {
    /// Demos of this mode.
    pub n: usize,
    /// Their mean Eq. 8 legibility.
    pub legibility_mean: f64,
    /// Mean of their Eq. 8 start term (`glmm_metrics::start_term`); the difference to
    /// `legibility_mean` is what the mode's path shape adds.
    #[serde(default)]
    pub start_term_mean: f64,
    /// Smallest and largest legibility. Not serialised (`summary.json` records only the means);
    /// `[+∞, −∞]` after deserialising.
    #[serde(skip, default = "empty_range")]
    pub legibility_range: [f64; 2],
}

fn empty_range() -> [f64; 2] {
    [f64::INFINITY, f64::NEG_INFINITY]
}

impl ModeStats {
    /// Per approach mode (the demos' `mode` attribute, `"?"` if absent), over the demos at
    /// `indices` (in that order): count, mean and range of `legibility` and mean of
    /// `start_term` (both one value per demo, on the same scale). Indices past the end of any of
    /// the three slices are skipped.
    pub fn by_mode(
        demos: &[Demo],
        legibility: &[f64],
        start_term: &[f64],
        indices: &[usize],
    ) -> BTreeMap<String, ModeStats> {
        let mut out: BTreeMap<String, ModeStats> = BTreeMap::new();
        for &i in indices {
            let (Some(d), Some(&l), Some(&s)) =
                (demos.get(i), legibility.get(i), start_term.get(i))
            else {
                continue;
            };
            let e = out
                .entry(d.mode.clone().unwrap_or_else(|| "?".into()))
                .or_insert(ModeStats {
                    n: 0,
                    legibility_mean: 0.0,
                    start_term_mean: 0.0,
                    legibility_range: empty_range(),
                });
            e.n += 1;
            e.legibility_mean += l;
            e.start_term_mean += s;
            e.legibility_range = [e.legibility_range[0].min(l), e.legibility_range[1].max(l)];
        }
        for e in out.values_mut() {
            e.legibility_mean /= e.n as f64;
            e.start_term_mean /= e.n as f64;
        }
        out
    }
}

/// Indices of the top `fraction` of `scores` (at least one), most legible first.
pub fn top_fraction(scores: &[f64], fraction: f64) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..scores.len()).collect();
    idx.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
    let k = ((scores.len() as f64 * fraction).round() as usize)
        .clamp(1.min(scores.len()), scores.len());
    idx.truncate(k);
    idx
}

/// The analysis `make_demos` prints for a demo set (GLMM Fig. 2b/2c's selection): raw Eq. 8 by
/// approach mode over all demos and over the top 10 %, and a histogram of the scores.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct DemoReport {
    /// Raw Eq. 8 score of each demo ([`eq8_scores`]).
    pub scores: Vec<f64>,
    /// Indices of the top [`DemoReport::TOP_FRACTION`] by score, most legible first (Fig. 2c).
    pub top: Vec<usize>,
    /// Per mode, all demos.
    pub all_modes: BTreeMap<String, ModeStats>,
    /// Per mode, the top fraction.
    pub top_modes: BTreeMap<String, ModeStats>,
    /// Histogram of `scores`, [`DemoReport::HISTOGRAM_BINS`] bins over their range.
    pub histogram: Vec<HistogramBin>,
}

impl DemoReport {
    /// The fraction of demos GLMM Fig. 2c shows: the most legible 10 % by Eq. 8.
    pub const TOP_FRACTION: f64 = 0.1;
    /// Bins of the printed histogram.
    pub const HISTOGRAM_BINS: usize = 12;

    /// Scores `demos` and builds the report.
    ///
    /// # Errors
    /// A demo without the keys Eq. 8 needs ([`Demo::eq8_episode`]), or an Eq. 8 error.
    pub fn new(demos: &[Demo]) -> Result<Self> {
        let scores = eq8_scores(demos)?;
        let starts = start_terms(demos)?;
        let all: Vec<usize> = (0..demos.len()).collect();
        let top = top_fraction(&scores, Self::TOP_FRACTION);
        Ok(Self {
            all_modes: ModeStats::by_mode(demos, &scores, &starts, &all),
            top_modes: ModeStats::by_mode(demos, &scores, &starts, &top),
            histogram: histogram(&scores, Self::HISTOGRAM_BINS)?,
            scores,
            top,
        })
    }

    /// The report as printed by `make_demos`: one line per mode (n, mean, range) for all demos
    /// and for the top 10 %, then the histogram drawn with `#`.
    pub fn text(&self) -> String {
        let mut s = String::new();
        for (name, modes) in [
            ("all demos", &self.all_modes),
            ("top 10 %", &self.top_modes),
        ] {
            s.push_str(&format!(
                "Eq. 8 legibility (raw) by approach mode, {name}:\n"
            ));
            for (mode, m) in modes {
                let (n, mean, [lo, hi]) = (m.n, m.legibility_mean, m.legibility_range);
                s.push_str(&format!(
                    "  {mode:<10} n = {n:3}  mean {mean:.3}  range [{lo:.3}, {hi:.3}]\n"
                ));
            }
        }
        s.push_str("Eq. 8 histogram (all demos):\n");
        for b in &self.histogram {
            let (lo, hi, count) = (b.lo, b.hi, b.count);
            s.push_str(&format!(
                "  [{lo:.3}, {hi:.3})  {count:4}  {}\n",
                "#".repeat(count)
            ));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn top_fraction_is_most_legible_first() {
        let v = [0.0, 1.0, 2.0, 3.0, 10.0];
        assert_eq!(top_fraction(&v, 0.4), [4, 3]);
        assert_eq!(top_fraction(&v, 0.01), [4]);
        assert!(top_fraction(&[], 0.1).is_empty());
    }

    #[test]
    fn by_mode_counts_means_and_ranges() {
        let demo = |mode: Option<&str>| Demo {
            name: "demo_0".into(),
            obs: BTreeMap::new(),
            next_obs: None,
            actions: robomimic::Matrix::with_dim(4),
            rewards: vec![],
            dones: vec![],
            target: None,
            reset_seed: None,
            mode: mode.map(str::to_string),
        };
        let demos = [
            demo(Some("arc")),
            demo(None),
            demo(Some("arc")),
            demo(Some("legible")),
        ];
        let (l, s) = ([1.0, 2.0, 3.0, 4.0], [0.5, 0.5, 1.5, 2.0]);
        let m = ModeStats::by_mode(&demos, &l, &s, &[0, 1, 2, 3, 9]);
        assert_eq!(m.keys().collect::<Vec<_>>(), ["?", "arc", "legible"]);
        let arc = &m["arc"];
        assert_eq!(
            (arc.n, arc.legibility_mean, arc.start_term_mean),
            (2, 2.0, 1.0)
        );
        assert_eq!(arc.legibility_range, [1.0, 3.0]);
        // the range is not part of the JSON
        let json = serde_json::to_string(arc).unwrap();
        assert_eq!(
            json,
            r#"{"n":2,"legibility_mean":2.0,"start_term_mean":1.0}"#
        );
        let back: ModeStats = serde_json::from_str(&json).unwrap();
        assert_eq!(back.legibility_range, [f64::INFINITY, f64::NEG_INFINITY]);
    }
}
