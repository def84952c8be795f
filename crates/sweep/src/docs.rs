//! `sweep docs [--check]`: every table and result the docs quote, regenerated from the committed
//! records.
//!
//! `README.md` and `docs/*.md` (under `--root`, default the current folder) hold generated blocks:
//!
//! ```text
//! <!-- generated: NAME key=value key=value -->
//! …body, replaced by what generator NAME renders…
//! <!-- /generated -->
//! ```
//!
//! A block whose start marker ends its line is a block (its body is whole lines); with both markers
//! on one line it is inline (the body is the text between them). A value with spaces is written in
//! double quotes (`config="a b"`). Paths are relative to the root. `sweep docs` rewrites every body;
//! `sweep docs --check` writes nothing and fails, naming the file, line and block, when a body
//! differs from what the records give.
//!
//! Generators:
//! * `table sweep=DIR [part=algorithms|tests|goal] [config=ID]`: the sweep's `tables.md` (or one of
//!   its tables, or the rows of one configuration), as `sweep aggregate` writes it;
//! * `glmm-headline sweep=DIR [config=ID]`: the GLMM headline of one configuration
//!   ([`crate::headline`]);
//! * `file path=FILE`: a file as it is (a generated file whose inputs are not committed, e.g. a
//!   Busch sweep's `robustness.md`);
//! * inline, for numbers in prose: `value sweep=DIR config=ID metric=PATH [show=ci|mean]` (a
//!   metric of `sweep_summary.json`, e.g. `algorithms.GLMM.legibility_mean`: `.664 ± .177` or
//!   `.664`; with `minus=PATH` the per-seed paired difference of the two metrics, over the seeds
//!   that have both, `show=ci|mean|positive`: `−.025 ± .031`, `−.025`, `1 of 5`) and `test sweep=DIR config=ID a=GLMM b=VAE metric=M show=difference|positive|
//!   wilcoxon|wilcoxon-holm|welch|welch-holm` (one test across seeds: `+.159 ± .111`, `5 of 5`,
//!   `.0625`, `1.9e-21`);
//! * `trend sweep=DIR axis=PATH hold=METRIC:BAND,… [cost=METRIC,…] [tied=PATH,…]`: the slope of every test's
//!   per-seed difference along the numeric override `axis`, per group of the other overrides,
//!   (`tied` overrides change with the axis and do not split groups), with its 95 % interval and
//!   the grows / shrinks / holds / unresolved reading
//!   ([`crate::trend`]).
//!
//! A sweep folder's records are read as: every run committed (`runs.json` and every run's marker)
//! → aggregated again in memory by this code; otherwise its `sweep_summary.json`, rendered by this
//! code (derived fields such as the Holm-adjusted p's computed again).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::aggregate::{Metric, SweepSummary, read_summary_file, summarise, tables_md};
use crate::error::{Error, Result, io};
use crate::headline::{dec3, find_config, glmm_headline, mean_cell, p_value, signed_cell, signed3};
use crate::plan::Plan;

const START: &str = "<!-- generated:";
const END: &str = "<!-- /generated -->";
const CLOSE: &str = "-->";

/// One generated block of a doc.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Block {
    /// Line of the start marker (1-based).
    pub line: usize,
    /// What the marker says: `NAME key=value …`.
    pub spec: String,
    /// Byte range of the body (between the start marker's `-->` and the end marker).
    pub body: std::ops::Range<usize>,
    /// Whether the start marker ends its line (a block of whole lines) rather than inline.
    pub block: bool,
}

/// What happened to one block.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Outcome {
    /// The doc, relative to the root.
    pub file: PathBuf,
    /// The start marker's line.
    pub line: usize,
    /// The block's spec.
    pub spec: String,
    /// Whether the committed body differs from what the records give.
    pub differs: bool,
    /// The first differing line, (committed, generated), when it differs.
    pub first_difference: Option<(String, String)>,
}

fn bad(file: &Path, entry: &str, reason: impl Into<String>) -> Error {
    Error::InvalidEntry {
        file: file.to_path_buf(),
        entry: entry.to_string(),
        reason: reason.into(),
    }
}

/// `text` with the inside of every fenced code block (``` or ~~~) blanked to spaces, byte for
/// byte, so that markers shown as examples in code are not blocks.
fn mask_fences(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut fence: Option<&str> = None;
    for line in text.split_inclusive('\n') {
        let t = line.trim_start();
        let opens = ["```", "~~~"].into_iter().find(|f| t.starts_with(f));
        match (fence, opens) {
            (None, Some(f)) => {
                fence = Some(f);
                out.push_str(line);
            }
            (Some(f), Some(g)) if f == g => {
                fence = None;
                out.push_str(line);
            }
            (Some(_), _) => {
                out.extend(line.bytes().map(|b| if b == b'\n' { '\n' } else { ' ' }));
            }
            (None, None) => out.push_str(line),
        }
    }
    out
}

/// The generated blocks of `text`, outside fenced code blocks (`file` names it in errors: a start
/// marker without `-->`, a block without its end marker, a block inside a block, an end marker
/// without a block).
pub fn find_blocks(file: &Path, text: &str) -> Result<Vec<Block>> {
    let line_of = |pos: usize| text[..pos].matches('\n').count() + 1;
    let masked = mask_fences(text);
    let text = masked.as_str();
    let mut blocks = Vec::new();
    let mut pos = 0;
    loop {
        let next_start = text[pos..].find(START).map(|i| i + pos);
        let next_end = text[pos..].find(END).map(|i| i + pos);
        let start = match (next_start, next_end) {
            (None, None) => break,
            (None, Some(e)) => {
                return Err(bad(
                    file,
                    &format!("line {}", line_of(e)),
                    "an end marker without a block",
                ));
            }
            (Some(s), Some(e)) if e < s => {
                return Err(bad(
                    file,
                    &format!("line {}", line_of(e)),
                    "an end marker without a block",
                ));
            }
            (Some(s), _) => s,
        };
        let spec_from = start + START.len();
        let close = text[spec_from..]
            .find(CLOSE)
            .map(|i| i + spec_from)
            .ok_or_else(|| {
                bad(
                    file,
                    &format!("line {}", line_of(start)),
                    "a start marker without its closing `-->`",
                )
            })?;
        let spec = text[spec_from..close].trim().to_string();
        if spec.contains('\n') {
            return Err(bad(
                file,
                &format!("line {}", line_of(start)),
                "a start marker must be on one line",
            ));
        }
        let body_from = close + CLOSE.len();
        let end = text[body_from..]
            .find(END)
            .map(|i| i + body_from)
            .ok_or_else(|| {
                bad(
                    file,
                    &format!("line {}: {spec}", line_of(start)),
                    "no `<!-- /generated -->` after this block",
                )
            })?;
        if let Some(inner) = text[body_from..end].find(START) {
            return Err(bad(
                file,
                &format!("line {}: {spec}", line_of(start)),
                format!(
                    "a block starts inside it (line {}) before its end marker",
                    line_of(body_from + inner)
                ),
            ));
        }
        let block = text[body_from..].starts_with('\n');
        let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
        if !block && text[line_start..start].trim().is_empty() {
            return Err(bad(
                file,
                &format!("line {}: {spec}", line_of(start)),
                "an inline block must not begin its line (Markdown would read the whole line as \
                 HTML): put a word before it",
            ));
        }
        blocks.push(Block {
            line: line_of(start),
            spec,
            body: body_from..end,
            block,
        });
        pos = end + END.len();
    }
    Ok(blocks)
}

/// `NAME key=value …` split into the name and its arguments (a value may be double-quoted).
fn parse_spec(file: &Path, spec: &str) -> Result<(String, BTreeMap<String, String>)> {
    let mut tokens = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    for ch in spec.chars() {
        match ch {
            '"' => quoted = !quoted,
            c if c.is_whitespace() && !quoted => {
                if !cur.is_empty() {
                    tokens.push(std::mem::take(&mut cur));
                }
            }
            c => cur.push(c),
        }
    }
    if quoted {
        return Err(bad(file, spec, "an unclosed double quote"));
    }
    if !cur.is_empty() {
        tokens.push(cur);
    }
    let mut it = tokens.into_iter();
    let name = it
        .next()
        .ok_or_else(|| bad(file, spec, "no generator named"))?;
    let mut args = BTreeMap::new();
    for tok in it {
        let (k, v) = tok
            .split_once('=')
            .ok_or_else(|| bad(file, spec, format!("`{tok}` is not key=value")))?;
        if args.insert(k.to_string(), v.to_string()).is_some() {
            return Err(bad(file, spec, format!("`{k}` given twice")));
        }
    }
    Ok((name, args))
}

/// Where a sweep's numbers came from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Source {
    /// Every run's records are committed and were aggregated again.
    Runs(usize),
    /// The sweep's `sweep_summary.json` (its runs are not committed).
    Summary,
}

/// The summary of the sweep folder `dir`: its runs aggregated again when all are there, else its
/// `sweep_summary.json` (module docs).
pub fn load_sweep(dir: &Path) -> Result<(SweepSummary, Source)> {
    if dir.join("runs.json").is_file() {
        let plan = Plan::open(dir)?;
        if plan.pending().is_empty() {
            return Ok((summarise(&plan)?, Source::Runs(plan.runs().len())));
        }
    }
    let file = dir.join("sweep_summary.json");
    if file.is_file() {
        return Ok((read_summary_file(&file)?, Source::Summary));
    }
    Err(Error::BadSummary {
        file: dir.to_path_buf(),
        reason: "has neither every run's records (runs.json and each run's sweep_done.json) nor a sweep_summary.json".into(),
    })
}

/// The tables of a rendered `tables.md` and what precedes them, by part: `algorithms`, `tests`
/// (with its caption), `goal` (with its caption). Paragraphs are separated by blank lines.
fn select_part(md: &str, part: &str) -> Option<String> {
    let paras: Vec<&str> = md
        .split("\n\n")
        .map(|p| p.trim_matches('\n'))
        .filter(|p| !p.is_empty())
        .collect();
    let header = match part {
        "algorithms" => "| configuration | seeds |",
        "tests" => "| configuration | comparison |",
        "goal" => "| configuration | measure | setting |",
        _ => return None,
    };
    let i = paras.iter().position(|p| p.starts_with(header))?;
    let mut out = Vec::new();
    if i > 0 && !paras[i - 1].starts_with('|') && !paras[i - 1].starts_with("provenance:") {
        out.push(paras[i - 1]);
    }
    out.push(paras[i]);
    Some(out.join("\n\n"))
}

/// Keep only the table rows whose first cell is `id` (headers, separators and text stay).
fn filter_config(md: &str, id: &str) -> String {
    let mut out = String::new();
    let mut in_table_body = false;
    for line in md.lines() {
        if line.starts_with('|') {
            if line.starts_with("|---") {
                in_table_body = true;
            } else if in_table_body {
                let first = line.trim_start_matches('|').split('|').next().unwrap_or("");
                if first.trim() != id {
                    continue;
                }
            }
        } else {
            in_table_body = false;
        }
        out.push_str(line);
        out.push('\n');
    }
    out
}

/// Renders blocks, each sweep folder read once.
#[derive(Debug, Default)]
pub struct Renderer {
    root: PathBuf,
    cache: BTreeMap<PathBuf, (SweepSummary, Source)>,
}

impl Renderer {
    /// A renderer whose paths are relative to `root`.
    pub fn new(root: &Path) -> Self {
        Self {
            root: root.to_path_buf(),
            cache: BTreeMap::new(),
        }
    }

    fn sweep(&mut self, rel: &str) -> Result<&(SweepSummary, Source)> {
        let dir = self.root.join(rel);
        if !self.cache.contains_key(&dir) {
            let loaded = load_sweep(&dir)?;
            self.cache.insert(dir.clone(), loaded);
        }
        Ok(&self.cache[&dir])
    }

    /// What the block `spec` of `file` renders to (without the surrounding newlines).
    pub fn render(&mut self, file: &Path, spec: &str) -> Result<String> {
        let (name, args) = parse_spec(file, spec)?;
        let allowed: &[&str] = match name.as_str() {
            "table" => &["sweep", "part", "config"],
            "glmm-headline" => &["sweep", "config"],
            "file" => &["path"],
            "value" => &["sweep", "config", "metric", "minus", "show"],
            "test" => &["sweep", "config", "a", "b", "metric", "show"],
            "trend" => &["sweep", "axis", "hold", "cost", "tied"],
            other => {
                return Err(bad(
                    file,
                    spec,
                    format!(
                        "no generator `{other}` (there are: table, glmm-headline, file, value, test, trend)"
                    ),
                ));
            }
        };
        if let Some(k) = args.keys().find(|k| !allowed.contains(&k.as_str())) {
            return Err(bad(
                file,
                spec,
                format!("`{name}` takes {}, not `{k}`", allowed.join(", ")),
            ));
        }
        let need = |k: &str| {
            args.get(k)
                .cloned()
                .ok_or_else(|| bad(file, spec, format!("`{name}` needs {k}=…")))
        };
        match name.as_str() {
            "file" => {
                let path = self.root.join(need("path")?);
                let text = std::fs::read_to_string(&path).map_err(io(&path, "read"))?;
                Ok(text.trim_end_matches('\n').to_string())
            }
            "table" => {
                let rel = need("sweep")?;
                let (summary, _) = self.sweep(&rel)?;
                let mut md = tables_md(summary);
                if let Some(part) = args.get("part") {
                    md = select_part(&md, part).ok_or_else(|| {
                        bad(
                            file,
                            spec,
                            format!(
                                "`{rel}` has no `{part}` table (parts: algorithms, tests, goal)"
                            ),
                        )
                    })?;
                }
                if let Some(id) = args.get("config") {
                    if !summary.configurations.iter().any(|c| &c.id == id) {
                        return Err(bad(
                            file,
                            spec,
                            format!("`{rel}` has no configuration `{id}`"),
                        ));
                    }
                    md = filter_config(&md, id);
                }
                Ok(md.trim_matches('\n').to_string())
            }
            "glmm-headline" => {
                let rel = need("sweep")?;
                let (summary, source) = self.sweep(&rel)?;
                if summary.study != crate::spec::StudyKind::Glmm {
                    return Err(bad(file, spec, format!("`{rel}` is not a GLMM sweep")));
                }
                let c = find_config(summary, args.get("config").map(String::as_str))
                    .map_err(|why| bad(file, spec, why))?;
                let from = match source {
                    Source::Runs(n) => format!("the {n} committed runs of `{rel}`"),
                    Source::Summary => format!("`{rel}/sweep_summary.json`"),
                };
                Ok(glmm_headline(summary, c, &from)
                    .trim_end_matches('\n')
                    .to_string())
            }
            "value" => {
                let (rel, metric) = (need("sweep")?, need("metric")?);
                let (summary, _) = self.sweep(&rel)?;
                let c = find_config(summary, args.get("config").map(String::as_str))
                    .map_err(|why| bad(file, spec, why))?;
                let get = |name: &str| {
                    c.metrics.get(name).ok_or_else(|| {
                        bad(
                            file,
                            spec,
                            format!("configuration `{}` has no metric `{name}`", c.id),
                        )
                    })
                };
                let m = get(&metric)?;
                let Some(minus) = args.get("minus") else {
                    return match args.get("show").map_or("ci", String::as_str) {
                        "ci" => Ok(mean_cell(Some(m))),
                        "mean" => m
                            .mean
                            .map(dec3)
                            .ok_or_else(|| bad(file, spec, "the metric has no value on any seed")),
                        other => Err(bad(file, spec, format!("show={other}: use ci or mean"))),
                    };
                };
                // The per-seed paired difference metric − minus, over the seeds with both.
                let d = paired_difference(m, get(minus)?);
                match args.get("show").map_or("ci", String::as_str) {
                    "ci" => Ok(signed_cell(&d)),
                    "mean" => d
                        .mean
                        .map(signed3)
                        .ok_or_else(|| bad(file, spec, "no seed has both metrics")),
                    "positive" => {
                        let x: Vec<f64> = d.values.iter().flatten().copied().collect();
                        let up = x.iter().filter(|&&v| v > 0.0).count();
                        Ok(format!("{up} of {}", x.len()))
                    }
                    other => Err(bad(
                        file,
                        spec,
                        format!("show={other}: with minus=, use ci, mean or positive"),
                    )),
                }
            }
            "test" => {
                let rel = need("sweep")?;
                let (a, b, metric) = (need("a")?, need("b")?, need("metric")?);
                let (summary, _) = self.sweep(&rel)?;
                let c = find_config(summary, args.get("config").map(String::as_str))
                    .map_err(|why| bad(file, spec, why))?;
                let t = summary
                    .tests
                    .iter()
                    .find(|t| t.config_id == c.id && t.a == a && t.b == b && t.metric == metric)
                    .ok_or_else(|| {
                        bad(
                            file,
                            spec,
                            format!("no test {a} vs {b} on {metric} in `{}`", c.id),
                        )
                    })?;
                let p = |x: Option<f64>, what: &str| {
                    x.map(p_value)
                        .ok_or_else(|| bad(file, spec, format!("the test has no {what} p")))
                };
                match args.get("show").map_or("difference", String::as_str) {
                    "difference" => Ok(signed_cell(&t.mean_difference)),
                    "positive" => Ok(format!("{} of {}", t.n_positive, t.seeds.len())),
                    "wilcoxon" => p(t.wilcoxon.as_ref().map(|w| w.p_value), "Wilcoxon"),
                    "wilcoxon-holm" => p(t.wilcoxon_holm, "Holm-adjusted Wilcoxon"),
                    "welch" => p(t.pooled_welch.as_ref().map(|w| w.p_value), "pooled Welch"),
                    "welch-holm" => p(t.pooled_welch_holm, "Holm-adjusted pooled Welch"),
                    other => Err(bad(
                        file,
                        spec,
                        format!(
                            "show={other}: use difference, positive, wilcoxon, wilcoxon-holm, welch or welch-holm"
                        ),
                    )),
                }
            }
            "trend" => {
                let (rel, axis) = (need("sweep")?, need("axis")?);
                let mut hold = BTreeMap::new();
                for pair in need("hold")?.split(',') {
                    let parsed = pair
                        .split_once(':')
                        .and_then(|(m, d)| Some((m.to_string(), d.parse::<f64>().ok()?)))
                        .filter(|(_, d)| d.is_finite() && *d >= 0.0);
                    let (m, d) = parsed.ok_or_else(|| {
                        bad(file, spec, format!("hold: `{pair}` is not metric:band"))
                    })?;
                    hold.insert(m, d);
                }
                let cost: Vec<String> = args
                    .get("cost")
                    .map(|c| c.split(',').map(str::to_string).collect())
                    .unwrap_or_default();
                let tied: Vec<String> = args
                    .get("tied")
                    .map(|c| c.split(',').map(str::to_string).collect())
                    .unwrap_or_default();
                let (summary, _) = self.sweep(&rel)?;
                let rows = crate::trend::trends(summary, &axis, &hold, &cost, &tied)
                    .map_err(|why| bad(file, spec, why))?;
                Ok(crate::trend::trend_md(&rows, &axis)
                    .trim_end_matches('\n')
                    .to_string())
            }
            _ => unreachable!("checked above"),
        }
    }
}

/// `a − b` seed by seed (None where either has no number), over seeds as any metric.
fn paired_difference(a: &Metric, b: &Metric) -> Metric {
    let values = a
        .values
        .iter()
        .zip(&b.values)
        .map(|(x, y)| Some((*x)? - (*y)?))
        .collect();
    Metric::new(values)
}

/// The docs under `root`: `README.md` and `docs/*.md`, in that order (sorted by name).
pub fn doc_files(root: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    if root.join("README.md").is_file() {
        files.push(PathBuf::from("README.md"));
    }
    let docs = root.join("docs");
    if docs.is_dir() {
        let mut md: Vec<PathBuf> = std::fs::read_dir(&docs)
            .map_err(io(&docs, "read folder"))?
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "md"))
            .filter_map(|p| p.file_name().map(|n| PathBuf::from("docs").join(n)))
            .collect();
        md.sort();
        files.extend(md);
    }
    Ok(files)
}

fn first_difference(old: &str, new: &str) -> (String, String) {
    let (mut a, mut b) = (old.lines(), new.lines());
    loop {
        match (a.next(), b.next()) {
            (Some(x), Some(y)) if x == y => continue,
            (x, y) => {
                return (
                    x.unwrap_or("(end of block)").to_string(),
                    y.unwrap_or("(end of block)").to_string(),
                );
            }
        }
    }
}

/// Regenerate (or with `check`, only compare) every block of the docs under `root`. Returns one
/// [`Outcome`] per block; without `check` the changed docs are rewritten atomically.
pub fn run_docs(root: &Path, check: bool) -> Result<Vec<Outcome>> {
    let mut renderer = Renderer::new(root);
    let mut outcomes = Vec::new();
    for rel in doc_files(root)? {
        let path = root.join(&rel);
        let text = std::fs::read_to_string(&path).map_err(io(&path, "read"))?;
        let blocks = find_blocks(&rel, &text)?;
        if blocks.is_empty() {
            continue;
        }
        let mut out = String::with_capacity(text.len());
        let mut last = 0;
        for b in &blocks {
            let rendered = renderer.render(&rel, &b.spec).map_err(|e| match e {
                Error::InvalidEntry { .. } => e,
                other => bad(
                    &rel,
                    &format!("line {}: {}", b.line, b.spec),
                    other.to_string(),
                ),
            })?;
            let body = if b.block {
                format!("\n{rendered}\n")
            } else {
                rendered
            };
            let old = &text[b.body.clone()];
            let differs = old != body;
            outcomes.push(Outcome {
                file: rel.clone(),
                line: b.line,
                spec: b.spec.clone(),
                differs,
                first_difference: differs.then(|| first_difference(old, &body)),
            });
            out.push_str(&text[last..b.body.start]);
            out.push_str(&body);
            last = b.body.end;
        }
        out.push_str(&text[last..]);
        if !check && out != text {
            study_kit::fs::write_atomic(&path, out.as_bytes())?;
        }
    }
    Ok(outcomes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_are_found_inline_and_whole_and_bad_markers_are_named() {
        let f = Path::new("x.md");
        let text = "a\n<!-- generated: table sweep=s -->\nold\n<!-- /generated -->\nb <!-- generated: file path=p -->v<!-- /generated --> c\n";
        let b = find_blocks(f, text).unwrap();
        assert_eq!(b.len(), 2);
        assert_eq!(
            (b[0].line, b[0].spec.as_str(), b[0].block),
            (2, "table sweep=s", true)
        );
        assert_eq!(&text[b[0].body.clone()], "\nold\n");
        assert_eq!((b[1].line, b[1].block), (5, false));
        assert_eq!(&text[b[1].body.clone()], "v");
        for (bad_text, what) in [
            (
                "<!-- generated: table sweep=s -->\nx\n",
                "no `<!-- /generated -->`",
            ),
            ("x\n<!-- /generated -->\n", "an end marker without a block"),
            (
                "<!-- generated: a -->\n<!-- generated: b -->\n<!-- /generated -->\n",
                "a block starts inside it (line 2)",
            ),
            ("<!-- generated: a \n", "without its closing"),
            (
                "  <!-- generated: a -->1<!-- /generated --> x\n",
                "must not begin its line",
            ),
        ] {
            let e = find_blocks(f, bad_text).unwrap_err().to_string();
            assert!(e.contains(what) && e.contains("x.md"), "{e}");
        }
    }

    #[test]
    fn markers_in_fenced_code_are_examples_not_blocks() {
        let text = "```text\n<!-- generated: NAME key=value … -->\n<!-- /generated -->\n```\n~~~\n<!-- generated: x\n~~~\n<!-- generated: file path=p -->\nold\n<!-- /generated -->\n";
        let b = find_blocks(Path::new("x.md"), text).unwrap();
        assert_eq!(b.len(), 1);
        assert_eq!((b[0].line, b[0].spec.as_str()), (8, "file path=p"));
        assert_eq!(&text[b[0].body.clone()], "\nold\n");
    }

    #[test]
    fn specs_parse_with_quotes_and_equals_in_values() {
        let f = Path::new("x.md");
        let (name, args) =
            parse_spec(f, "glmm-headline sweep=docs/s config=\"a=1, b\" x=y=z").unwrap();
        assert_eq!(name, "glmm-headline");
        assert_eq!(args["config"], "a=1, b");
        assert_eq!(args["x"], "y=z");
        assert!(parse_spec(f, "t novalue").is_err());
        assert!(parse_spec(f, "t a=1 a=2").is_err());
        assert!(parse_spec(f, "t a=\"1").is_err());
        assert!(parse_spec(f, "").is_err());
    }

    #[test]
    fn parts_and_configurations_are_selected() {
        let md = "provenance: all 2 runs: x\n\n| configuration | seeds | algorithm |\n|---|---|---|\n| a | 2 | VAE |\n| b | 2 | VAE |\n\nTests across seeds …\n\n| configuration | comparison |\n|---|---|\n| a | GLMM − VAE |\n\nmean ± …\n";
        assert_eq!(
            select_part(md, "algorithms").unwrap(),
            "| configuration | seeds | algorithm |\n|---|---|---|\n| a | 2 | VAE |\n| b | 2 | VAE |"
        );
        assert_eq!(
            select_part(md, "tests").unwrap(),
            "Tests across seeds …\n\n| configuration | comparison |\n|---|---|\n| a | GLMM − VAE |"
        );
        assert_eq!(select_part(md, "goal"), None);
        let only_b = filter_config(md, "b");
        assert!(only_b.contains("| b | 2 | VAE |") && !only_b.contains("| a |"));
        assert!(only_b.contains("provenance: all 2 runs"));
    }
}
