//! What made the aggregated runs: each run's `provenance.json` ([`study_kit::Provenance`], written
//! by the studies beside `summary.json`) compared field by field over the sweep.
//!
//! `sweep aggregate` puts a [`ProvenanceSummary`] in `sweep_summary.json` (per compared field of
//! [`study_kit::COMPARED_FIELDS`] its distinct values, in the order of the runs, and
//! which runs have which when there is more than one; the wall and finishing times are left out,
//! so the summary stays deterministic) and one line at the top of `tables.txt` and `tables.md`:
//! "runs differ in: isa (avx2: 3 runs, avx512: 2 runs); …" or "all 5 runs: commit …", and how many
//! runs have no record (runs made before provenance was written).

use serde::{Deserialize, Serialize};
use serde_json::Value;
use study_kit::COMPARED_FIELDS;
use study_kit::Provenance;

/// One value of a field and the runs that have it.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ValueRuns {
    /// The value as in `provenance.json`.
    pub value: Value,
    /// Runs with this value.
    pub n_runs: usize,
    /// Their ids, in the sweep's order; left out when every run with a record has this value.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub runs: Vec<String>,
}

/// The distinct values of one compared field.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct FieldValues {
    /// The field of `provenance.json` (`commit`, `isa`, …).
    pub field: String,
    /// Its distinct values, in the order of the first run that has each.
    pub values: Vec<ValueRuns>,
}

/// The provenance of the aggregated runs.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct ProvenanceSummary {
    /// Runs aggregated.
    pub runs: usize,
    /// Runs without a `provenance.json` (made before the studies wrote one).
    pub without_record: usize,
    /// Their ids (left out when none is missing or when none has a record).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub missing: Vec<String>,
    /// The fields in which the runs with a record differ, in [`COMPARED_FIELDS`] order.
    pub differ_in: Vec<String>,
    /// Every compared field with its values (empty when no run has a record).
    pub fields: Vec<FieldValues>,
}

impl ProvenanceSummary {
    /// Compare the records of `runs` (run id, its provenance or `None`), in the sweep's order.
    pub fn new(runs: &[(String, Option<Provenance>)]) -> Self {
        let with: Vec<(&String, Value)> = runs
            .iter()
            .filter_map(|(id, p)| {
                p.as_ref()
                    .map(|p| (id, serde_json::to_value(p).unwrap_or_default()))
            })
            .collect();
        let mut fields = Vec::new();
        let mut differ_in = Vec::new();
        if !with.is_empty() {
            for f in COMPARED_FIELDS {
                let mut values: Vec<(Value, Vec<String>)> = Vec::new();
                for (id, v) in &with {
                    let x = v.get(f).cloned().unwrap_or(Value::Null);
                    match values.iter_mut().find(|(y, _)| *y == x) {
                        Some((_, ids)) => ids.push((*id).clone()),
                        None => values.push((x, vec![(*id).clone()])),
                    }
                }
                let several = values.len() > 1;
                if several {
                    differ_in.push(f.to_string());
                }
                fields.push(FieldValues {
                    field: f.to_string(),
                    values: values
                        .into_iter()
                        .map(|(value, ids)| ValueRuns {
                            value,
                            n_runs: ids.len(),
                            runs: if several { ids } else { Vec::new() },
                        })
                        .collect(),
                });
            }
        }
        let missing: Vec<String> = runs
            .iter()
            .filter(|(_, p)| p.is_none())
            .map(|(id, _)| id.clone())
            .collect();
        Self {
            runs: runs.len(),
            without_record: missing.len(),
            missing: if with.is_empty() { Vec::new() } else { missing },
            differ_in,
            fields,
        }
    }

    /// The lines that `tables.txt` and `tables.md` show (plain text, no Markdown).
    pub fn lines(&self) -> Vec<String> {
        let with = self.runs - self.without_record;
        if with == 0 {
            return vec![format!(
                "provenance: no run has a provenance record ({} runs, made before the studies wrote provenance.json)",
                self.runs
            )];
        }
        let mut out = Vec::new();
        let differ: Vec<String> = self
            .fields
            .iter()
            .filter(|f| f.values.len() > 1)
            .map(|f| {
                let vals: Vec<String> = f
                    .values
                    .iter()
                    .map(|v| format!("{}: {}", show(&f.field, &v.value), runs_word(v.n_runs)))
                    .collect();
                format!("{} ({})", f.field, vals.join(", "))
            })
            .collect();
        let shared: Vec<String> = self
            .fields
            .iter()
            .filter(|f| f.values.len() == 1)
            .map(|f| format!("{} {}", f.field, show(&f.field, &f.values[0].value)))
            .collect();
        if differ.is_empty() {
            out.push(format!(
                "provenance: all {}: {}",
                runs_word(with),
                shared.join(", ")
            ));
        } else {
            out.push(format!("provenance: runs differ in: {}", differ.join("; ")));
            if !shared.is_empty() {
                out.push(format!(
                    "provenance: shared by all {}: {}",
                    runs_word(with),
                    shared.join(", ")
                ));
            }
        }
        if self.without_record > 0 {
            out.push(format!(
                "provenance: {} {} no provenance record ({})",
                runs_word(self.without_record),
                if self.without_record == 1 {
                    "has"
                } else {
                    "have"
                },
                self.missing.join(", ")
            ));
        }
        out
    }
}

fn runs_word(n: usize) -> String {
    if n == 1 {
        "1 run".into()
    } else {
        format!("{n} runs")
    }
}

/// A value for the line: strings bare, the commit to 7 and the lock hash to 12 hex digits.
fn show(field: &str, v: &Value) -> String {
    match v {
        Value::String(s) => match field {
            "commit" if s.len() == 40 => s[..7].to_string(),
            "cargo_lock_sha256" if s.len() == 64 => s[..12].to_string(),
            _ => s.clone(),
        },
        Value::Null => "unknown".into(),
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(isa: &str) -> Provenance {
        Provenance {
            version: "0.1.0".into(),
            commit: "0123456789abcdef0123456789abcdef01234567".into(),
            tree_dirty: Some(false),
            cargo_lock_sha256: "ab".repeat(32),
            rustc: "rustc 1.95.0".into(),
            profile: "release".into(),
            target: "x86_64-unknown-linux-gnu".into(),
            cpu_model: "AMD EPYC".into(),
            cpu_best_isa: "avx512".into(),
            isa: isa.into(),
            jobs: 1,
            compute_threads: "1".into(),
            wall_s: 12.5,
            finished_unix_s: 1_700_000_000,
        }
    }

    #[test]
    fn identical_records_give_one_line_and_wall_times_are_not_compared() {
        let mut b = record("avx2");
        b.wall_s = 99.0;
        b.finished_unix_s += 60;
        let s = ProvenanceSummary::new(&[
            ("seed=0".into(), Some(record("avx2"))),
            ("seed=1".into(), Some(b)),
        ]);
        assert!(s.differ_in.is_empty());
        assert_eq!(s.without_record, 0);
        assert_eq!(
            s.lines(),
            [
                "provenance: all 2 runs: version 0.1.0, commit 0123456, tree_dirty false, \
              cargo_lock_sha256 abababababab, rustc rustc 1.95.0, profile release, \
              target x86_64-unknown-linux-gnu, cpu_model AMD EPYC, cpu_best_isa avx512, isa avx2, \
              jobs 1, compute_threads 1"
            ]
        );
        let json = serde_json::to_string(&s).unwrap();
        assert!(
            !json.contains("wall") && !json.contains("finished"),
            "{json}"
        );
    }

    #[test]
    fn differing_isa_is_named_with_its_runs_and_missing_records_are_counted() {
        let runs = [
            ("a".to_string(), Some(record("avx2"))),
            ("b".to_string(), Some(record("avx512"))),
            ("c".to_string(), Some(record("avx2"))),
            ("d".to_string(), None),
        ];
        let s = ProvenanceSummary::new(&runs);
        assert_eq!(s.differ_in, ["isa"]);
        assert_eq!((s.runs, s.without_record), (4, 1));
        assert_eq!(s.missing, ["d"]);
        let isa = s.fields.iter().find(|f| f.field == "isa").unwrap();
        assert_eq!(isa.values.len(), 2);
        assert_eq!(isa.values[0].runs, ["a", "c"]);
        assert_eq!(isa.values[1].runs, ["b"]);
        let lines = s.lines();
        assert_eq!(
            lines[0],
            "provenance: runs differ in: isa (avx2: 2 runs, avx512: 1 run)"
        );
        assert!(
            lines[1].starts_with("provenance: shared by all 3 runs: version 0.1.0, commit 0123456")
        );
        assert_eq!(lines[2], "provenance: 1 run has no provenance record (d)");
    }

    #[test]
    fn no_record_at_all_is_said_once() {
        let s = ProvenanceSummary::new(&[("a".into(), None), ("b".into(), None)]);
        assert!(s.fields.is_empty() && s.missing.is_empty());
        assert_eq!(s.without_record, 2);
        assert_eq!(
            s.lines(),
            [
                "provenance: no run has a provenance record (2 runs, made before the studies wrote provenance.json)"
            ]
        );
    }
}
