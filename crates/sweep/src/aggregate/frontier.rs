//! The frontier figures of a GLMM configuration with the diffusion actor (issue 15; the paper's
//! §7 trade-off): legibility (each of [`LEGIBILITY_MEASURES`]) against success, every algorithm
//! and every guidance weight a point with its 95 % CI over seeds on both axes. Classifier
//! guidance and classifier-free guidance are each joined in the order of their weight. Written
//! as `sweep_frontier_{eq8,posterior}[_<k>].{svg,png}` (`_<k>`, the configuration's index, when
//! the sweep has several); configurations without a diffusion algorithm get none.

use std::path::{Path, PathBuf};

use legible_figures::{ScatterChart, ScatterGroup, ScatterPoint, write_scatter_chart};

use super::LEVEL;
use super::glmm::{LEGIBILITY_MEASURES, algorithm_names, guidance_weight, is_diffusion};
use super::summary::{Metric, SweepSummary};
use crate::error::Result;
use crate::spec::StudyKind;

/// Write the frontier figures into `dir` (none for a Busch sweep).
pub(crate) fn frontier_figures(summary: &SweepSummary, dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    if summary.study != StudyKind::Glmm {
        return Ok(files);
    }
    let several = summary.configurations.len() > 1;
    for (k, c) in summary.configurations.iter().enumerate() {
        let names = algorithm_names(c);
        if !names.iter().any(|n| is_diffusion(n)) {
            continue;
        }
        for measure in &LEGIBILITY_MEASURES {
            let point = |name: &str, label: String| -> Option<ScatterPoint> {
                let sx = c.metrics.get(&format!("algorithms.{name}.success_rate"))?;
                let ly = c
                    .metrics
                    .get(&format!("algorithms.{name}.{}", measure.metric))?;
                let bar = |m: &Metric| m.ci.map(|ci| (ci.low, ci.high));
                Some(ScatterPoint {
                    label,
                    x: sx.mean?,
                    y: ly.mean?,
                    x_bar: bar(sx),
                    y_bar: bar(ly),
                })
            };
            // the points of one guidance method (classifier-free: `cfg`), by weight, labelled
            // `<label_key>=<w>`
            let weighted = |cfg: bool, label_key: &str| -> Vec<ScatterPoint> {
                let mut v: Vec<(f64, ScatterPoint)> = names
                    .iter()
                    .filter_map(|n| {
                        let w = guidance_weight(n, cfg)?;
                        point(n, format!("{label_key}={w}")).map(|p| (w, p))
                    })
                    .collect();
                v.sort_by(|a, b| a.0.total_cmp(&b.0));
                v.into_iter().map(|(_, p)| p).collect()
            };
            let others = |diffusion: bool| -> Vec<ScatterPoint> {
                names
                    .iter()
                    .filter(|n| {
                        is_diffusion(n) == diffusion
                            && guidance_weight(n, false).is_none()
                            && guidance_weight(n, true).is_none()
                    })
                    .filter_map(|n| point(n, n.clone()))
                    .collect()
            };
            let groups: Vec<ScatterGroup> = [
                ("VAE, G-VAE, GLMM and its variants", others(false), false),
                ("diffusion: unguided, best-of-N", others(true), false),
                (
                    "diffusion + classifier guidance (w)",
                    weighted(false, "w"),
                    true,
                ),
                (
                    "diffusion + classifier-free guidance (γ)",
                    weighted(true, "γ"),
                    true,
                ),
            ]
            .into_iter()
            .filter(|(_, points, _)| !points.is_empty())
            .map(|(label, points, joined)| ScatterGroup {
                label: label.into(),
                points,
                joined,
            })
            .collect();
            if groups.is_empty() {
                continue;
            }
            let stem = if several {
                format!("sweep_frontier_{}_{k}", measure.stem)
            } else {
                format!("sweep_frontier_{}", measure.stem)
            };
            let chart = ScatterChart {
                groups,
                title: format!(
                    "{}: legibility against success, mean and {:.0} % CI over {} seeds",
                    c.id,
                    100.0 * LEVEL,
                    c.seeds.len()
                ),
                x_desc: "success rate".into(),
                y_desc: measure.axis.into(),
            };
            let (svg, png) = write_scatter_chart(dir.join(stem), (1000, 700), &chart)?;
            files.push(svg);
            files.push(png);
        }
    }
    Ok(files)
}
