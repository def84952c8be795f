//! Reading a run's records: its `summary.json`, without the inputs and timings, flattened to
//! dotted paths of numbers, with what was not aggregated and why; and the lookups the tests
//! across seeds make in it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use serde_json::Value;

use crate::error::{Error, Result, io};

/// Keys, at any depth, that say how a run went rather than what it found (a resumed GLMM model's
/// `resumed_from_epoch`): an interrupted and resumed sweep aggregates to the same bytes.
const PROVENANCE: [&str; 1] = ["resumed_from_epoch"];

/// The keys that name an object in an array of rows.
const NAME_KEYS: [&str; 3] = ["model", "name", "algorithm"];

/// A JSON file.
pub(crate) fn read_summary(file: &Path) -> Result<Value> {
    let bytes = std::fs::read(file).map_err(io(file, "read"))?;
    serde_json::from_slice(&bytes).map_err(|source| Error::Json {
        file: file.to_path_buf(),
        source,
    })
}

/// A run's `summary.json` without the top-level keys in `excluded`, and its numbers by dotted
/// path; what is not aggregated goes into `skipped` (the first reason per path).
pub(crate) fn read_run_summary(
    file: &Path,
    excluded: &[&str],
    skipped: &mut BTreeMap<String, String>,
) -> Result<(Value, BTreeMap<String, f64>)> {
    let mut v = read_summary(file)?;
    if let Value::Object(m) = &mut v {
        for e in excluded {
            m.remove(*e);
        }
    } else {
        return Err(Error::BadSummary {
            file: file.to_path_buf(),
            reason: "is not a JSON object".into(),
        });
    }
    let mut out = BTreeMap::new();
    flatten(&v, "", &mut out, skipped);
    Ok((v, out))
}

/// The GLMM run's `failure_anatomy.json` in `dir`, when it has one: its `algorithms`' numbers
/// under `failure_anatomy.<algorithm>.<field>`, added to `out` (the thresholds and who analysed
/// it are not results).
pub(crate) fn add_failure_anatomy(
    dir: &Path,
    out: &mut BTreeMap<String, f64>,
    skipped: &mut BTreeMap<String, String>,
) -> Result<()> {
    let file = dir.join(glmm_study::failure_anatomy::FILE_NAME);
    if !file.exists() {
        return Ok(());
    }
    let v = read_summary(&file)?;
    let algorithms = v.get("algorithms").ok_or_else(|| Error::BadSummary {
        file: file.clone(),
        reason: "has no `algorithms`".into(),
    })?;
    flatten(algorithms, "failure_anatomy", out, skipped);
    Ok(())
}

fn flatten(
    v: &Value,
    path: &str,
    out: &mut BTreeMap<String, f64>,
    skipped: &mut BTreeMap<String, String>,
) {
    let mut skip = |why: &str| {
        skipped
            .entry(path.to_string())
            .or_insert_with(|| why.to_string());
    };
    match v {
        Value::Number(n) => match n.as_f64() {
            Some(x) => {
                out.insert(path.to_string(), x);
            }
            None => skip("number not representable as f64"),
        },
        Value::Object(m) => {
            for (k, x) in m {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                if PROVENANCE.contains(&k.as_str()) {
                    skipped
                        .entry(p)
                        .or_insert_with(|| "how the run went, not a result".to_string());
                    continue;
                }
                flatten(x, &p, out, skipped);
            }
        }
        Value::Array(items) => match named_items(items) {
            // one object per model or algorithm (GLMM `training`, the diagnostics' rows): each
            // is flattened under its name, e.g. `training.classifier.held_out.early`
            Some(named) => {
                for (name, item) in named {
                    flatten(&item, &format!("{path}.{name}"), out, skipped);
                }
            }
            None => skip("array"),
        },
        Value::Bool(_) => skip("boolean"),
        Value::String(_) => skip("string"),
        Value::Null => {}
    }
}

/// When every item of `items` is an object with the same one of [`NAME_KEYS`] holding a string,
/// and the names are distinct: (name, the object without that key) per item.
fn named_items(items: &[Value]) -> Option<Vec<(String, Value)>> {
    let first = items.first()?.as_object()?;
    let key = NAME_KEYS
        .into_iter()
        .find(|k| first.get(*k).is_some_and(Value::is_string))?;
    let mut seen = BTreeSet::new();
    items
        .iter()
        .map(|it| {
            let mut m = it.as_object()?.clone();
            let name = m.remove(key)?.as_str()?.to_string();
            seen.insert(name.clone())
                .then_some((name, Value::Object(m)))
        })
        .collect()
}

/// The array of numbers at `path` (None when absent or not all numbers).
pub(crate) fn number_array(v: &Value, path: &[&str]) -> Option<Vec<f64>> {
    let mut cur = v;
    for p in path {
        cur = cur.get(p)?;
    }
    cur.as_array()?.iter().map(Value::as_f64).collect()
}

/// The number at `path`.
pub(crate) fn number(v: &Value, path: &[&str]) -> Option<f64> {
    let mut cur = v;
    for p in path {
        cur = cur.get(p)?;
    }
    cur.as_f64()
}
