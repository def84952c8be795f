//! The GLMM headline of one configuration of a sweep, as the README quotes it: success, Eq. 8 and
//! Dragan's posterior measure per algorithm (mean ± 95 % t interval over seeds), and GLMM − VAE
//! and GLMM − G-VAE on each as paired per-seed differences with the seeds on which they are
//! positive, the exact Wilcoxon signed-rank p across seeds (the headline test) and the pooled
//! Welch p (the paper's test, which treats rollouts as independent), each with its Holm-adjusted
//! p over the configuration's tests. Rendered by `sweep docs` (`glmm-headline`).

use std::fmt::Write as _;

use glmm_study::Algorithm;

use crate::aggregate::{
    ConfigSummary, LEGIBILITY_MEASURES, Metric, SeedTest, SweepSummary, provenance_lines,
};

/// The algorithms of the headline, in the paper's order.
pub const ALGORITHMS: [Algorithm; 3] = [Algorithm::Vae, Algorithm::GVae, Algorithm::GLMM];

/// The baselines GLMM is compared with in the headline.
const BASELINES: [Algorithm; 2] = [Algorithm::Vae, Algorithm::GVae];

/// The measures of the headline: (metric, label).
pub const MEASURES: [(&str, &str); 3] = [
    ("success_rate", "success"),
    (LEGIBILITY_MEASURES[0].metric, LEGIBILITY_MEASURES[0].label),
    (LEGIBILITY_MEASURES[1].metric, LEGIBILITY_MEASURES[1].label),
];

/// `x` with three decimals, without the leading zero below 1 (`.948`, `−.039`, `16.250`).
pub fn dec3(x: f64) -> String {
    let s = format!("{:.3}", x.abs());
    let s = s.strip_prefix('0').unwrap_or(&s).to_string();
    if x < 0.0 && s.chars().any(|c| c.is_ascii_digit() && c != '0') {
        format!("−{s}")
    } else {
        s
    }
}

/// `x` with three decimals and its sign (`+.027`, `−.039`).
pub fn signed3(x: f64) -> String {
    let s = dec3(x);
    if s.starts_with('−') {
        s
    } else {
        format!("+{s}")
    }
}

/// A p-value: three significant digits from .001 up (`.0625`, `.25`, `1`), below that two in
/// scientific notation (`1.4e-5`).
pub fn p_value(p: f64) -> String {
    if !p.is_finite() {
        return "n/a".into();
    }
    if p >= 1.0 {
        return "1".into();
    }
    if p < 0.001 {
        return format!("{p:.1e}");
    }
    let decimals = (2 - p.log10().floor() as i32).max(0) as usize;
    let s = format!("{p:.decimals$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "1" {
        return s;
    }
    s.strip_prefix('0').map_or(s.clone(), str::to_string)
}

/// Mean ± half width, or the mean alone (one seed), or `n/a`.
pub fn mean_cell(m: Option<&Metric>) -> String {
    match m {
        Some(Metric { ci: Some(c), .. }) => format!("{} ± {}", dec3(c.mean), dec3(c.half_width)),
        Some(Metric { mean: Some(x), .. }) => dec3(*x),
        _ => "n/a".into(),
    }
}

/// A difference's mean ± half width with its sign (`+.027 ± .025`), or the mean alone.
pub fn signed_cell(m: &Metric) -> String {
    match (&m.ci, m.mean) {
        (Some(c), _) => format!("{} ± {}", signed3(c.mean), dec3(c.half_width)),
        (None, Some(x)) => signed3(x),
        _ => "n/a".into(),
    }
}

/// One comparison as the headline states it.
pub fn comparison_text(t: &SeedTest) -> String {
    let n = t.seeds.len();
    let mut s = format!(
        "{} − {} {}, positive on {} of {} seeds",
        t.a,
        t.b,
        signed_cell(&t.mean_difference),
        t.n_positive,
        n
    );
    if n < 2 {
        s.push_str(" (one seed: no test across seeds)");
    } else {
        match &t.wilcoxon {
            Some(w) => {
                let _ = write!(
                    s,
                    ": Wilcoxon signed-rank across seeds p = {} ({}",
                    p_value(w.p_value),
                    match w.method {
                        legible_stats::PMethod::Normal => "normal approximation",
                        _ => "exact",
                    }
                );
                if let Some(h) = t.wilcoxon_holm {
                    let _ = write!(
                        s,
                        "; Holm {} over the configuration's {} tests",
                        p_value(h),
                        t.wilcoxon_family
                    );
                }
                s.push(')');
            }
            None => {
                let _ = write!(
                    s,
                    ": no Wilcoxon test ({})",
                    t.wilcoxon_note.as_deref().unwrap_or("n/a")
                );
            }
        }
    }
    match &t.pooled_welch {
        Some(w) => {
            let _ = write!(
                s,
                "; the paper's test (pooled rollouts; treats rollouts as independent): Welch p = {} \
                 over {} vs {} rollouts",
                p_value(w.p_value),
                t.pooled_n[0],
                t.pooled_n[1]
            );
            if let Some(h) = t.pooled_welch_holm {
                let _ = write!(s, " (Holm {})", p_value(h));
            }
        }
        None => {
            let _ = write!(
                s,
                "; no pooled Welch test ({})",
                t.pooled_note.as_deref().unwrap_or("n/a")
            );
        }
    }
    s
}

fn seeds_text(seeds: &[u64]) -> String {
    let contiguous = seeds.windows(2).all(|w| w[1] == w[0] + 1);
    match seeds {
        [] => "no seeds".into(),
        [s] => format!("seed {s}"),
        [first, .., last] if contiguous => format!("seeds {first}–{last}"),
        _ => format!(
            "seeds {}",
            seeds
                .iter()
                .map(u64::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// The configuration `id` of `s`, or its only configuration when `id` is `None`.
pub fn find_config<'a>(
    s: &'a SweepSummary,
    id: Option<&str>,
) -> std::result::Result<&'a ConfigSummary, String> {
    let ids = || {
        s.configurations
            .iter()
            .map(|c| c.id.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    match id {
        Some(id) => s
            .configurations
            .iter()
            .find(|c| c.id == id)
            .ok_or_else(|| format!("no configuration `{id}` (the sweep has: {})", ids())),
        None if s.configurations.len() == 1 => Ok(&s.configurations[0]),
        None => Err(format!(
            "the sweep has {} configurations, name one with config=ID ({})",
            s.configurations.len(),
            ids()
        )),
    }
}

/// The headline bullet list (Markdown) of configuration `c` of `s`; `source` names the records.
pub fn glmm_headline(s: &SweepSummary, c: &ConfigSummary, source: &str) -> String {
    let mut t = String::new();
    let get = |alg: &str, m: &str| c.metrics.get(&format!("algorithms.{alg}.{m}"));
    let names = ALGORITHMS.map(|a| a.name());
    let glmm = Algorithm::GLMM.name();
    let _ = writeln!(
        t,
        "- from {source}, configuration `{}`, {} ({} seeds; mean ± half width of the {:.0} % t \
         interval over seeds; the seed is the unit of every test but the paper's)",
        c.id,
        seeds_text(&c.seeds),
        c.seeds.len(),
        100.0 * s.level
    );
    for (metric, label) in MEASURES {
        if names.iter().all(|a| get(a, metric).is_none()) {
            continue;
        }
        let cells: Vec<String> = names
            .iter()
            .map(|a| format!("{a} {}", mean_cell(get(a, metric))))
            .collect();
        let means: Vec<Option<f64>> = names
            .iter()
            .map(|a| get(a, metric).and_then(|m| m.mean))
            .collect();
        let ordering = match (metric, means.as_slice()) {
            ("success_rate", [Some(v), _, Some(g)]) => {
                format!(
                    " (the paper's VAE ≥ GLMM: {} on the means)",
                    if v >= g { "holds" } else { "does not hold" }
                )
            }
            (_, [Some(v), Some(gv), Some(g)]) if metric != "success_rate" => format!(
                " (GLMM the most legible: {} on the means)",
                if g > v && g > gv { "yes" } else { "no" }
            ),
            _ => String::new(),
        };
        let _ = writeln!(t, "- {label}: {}{ordering}", cells.join(", "));
        for b in BASELINES.map(|b| b.name()) {
            if let Some(test) = s
                .tests
                .iter()
                .find(|x| x.config_id == c.id && x.a == glmm && x.b == b && x.metric == metric)
            {
                let _ = writeln!(t, "  - {}", comparison_text(test));
            }
        }
    }
    for line in provenance_lines(s) {
        let _ = writeln!(t, "- {line}");
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_written_as_the_docs_write_them() {
        assert_eq!(dec3(0.9480), ".948");
        assert_eq!(dec3(-0.0394), "−.039");
        assert_eq!(dec3(-0.0001), ".000");
        assert_eq!(dec3(16.25), "16.250");
        assert_eq!(signed3(0.0271), "+.027");
        assert_eq!(signed3(-0.039), "−.039");
        assert_eq!(p_value(0.0625), ".0625");
        assert_eq!(p_value(0.25), ".25");
        assert_eq!(p_value(0.125), ".125");
        assert_eq!(p_value(0.0924), ".0924");
        assert_eq!(p_value(0.0078125), ".00781");
        assert_eq!(p_value(1.0), "1");
        assert_eq!(p_value(0.9999), "1");
        assert_eq!(p_value(1.369e-5), "1.4e-5");
        assert_eq!(p_value(0.5), ".5");
        assert_eq!(seeds_text(&[0, 1, 2, 3, 4]), "seeds 0–4");
        assert_eq!(seeds_text(&[0, 2]), "seeds 0, 2");
        assert_eq!(seeds_text(&[0]), "seed 0");
    }
}
