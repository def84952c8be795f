//! The mutator: byte-level and structure-aware mutations of a seed file, driven by a seeded
//! ChaCha8 generator (the same generator state gives the same input).
//!
//! Every input is one seed of the target's corpus with 1–4 stacked mutations. The byte-level
//! operations (bit flips, interesting bytes, inserts, deletions, duplications, truncation,
//! splices with another seed, interesting integers written at random offsets, and *inflation* of
//! small integers already in the file, which hits HDF5 dimensions and lengths) apply to every
//! format; JSON, XML and safetensors inputs also get operations that keep the file parseable
//! long enough to reach the checks behind the parser (a JSON value replaced by a huge, negative,
//! fractional or non-finite number, an array grown a thousandfold, deep nesting, a key removed or
//! added, a safetensors header or its embedded `legible` metadata mutated as JSON).

use rand::Rng;
use rand::seq::IndexedRandom;
use rand_chacha::ChaCha8Rng;
use serde_json::Value;

/// The format of a target's files: which structure-aware mutations apply.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// JSON text (configs, PI^BB state).
    Json,
    /// XML text (URDF).
    Xml,
    /// HDF5 (binary, little-endian integers and addresses).
    Hdf5,
    /// safetensors: an 8-byte little-endian header length, a JSON header, then raw tensor data.
    Safetensors,
}

/// Inputs are cut to this many bytes (keeps one input's parse time and memory small).
pub const MAX_INPUT_LEN: usize = 1 << 20;

/// Integers that break parsers: zero, one, sign and width boundaries, and "a huge count"
/// (10^12 elements).
const INTERESTING_INTS: &[u64] = &[
    0,
    1,
    2,
    0x7f,
    0x80,
    0xff,
    0x7fff,
    0xffff,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_ffff,
    0x1_0000_0000,
    1_000_000_000_000,
    0x7fff_ffff_ffff_ffff,
    0x8000_0000_0000_0000,
    u64::MAX,
    u64::MAX - 7,
];

/// Number spellings for JSON/XML text: huge, negative, fractional, beyond u64/f64, and the
/// non-finite spellings some parsers accept.
const INTERESTING_NUMBERS: &[&str] = &[
    "0",
    "-0",
    "-1",
    "0.5",
    "-0.0",
    "1e12",
    "1000000000000",
    "4294967296",
    "18446744073709551615",
    "18446744073709551616",
    "-9223372036854775808",
    "9223372036854775807",
    "1e308",
    "-1e308",
    "1e309",
    "1e-320",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "Infinity",
    "-Infinity",
    "1e999999999",
    "0x10",
    "",
];

/// Values for JSON numbers (serde_json cannot write NaN/∞; the text operations cover those).
const INTERESTING_JSON: &[f64] = &[
    0.0,
    -1.0,
    0.5,
    -0.5,
    1e12,
    4294967296.0,
    1.8446744073709552e19,
    1e308,
    -1e308,
    f64::MIN_POSITIVE,
    5e-324,
];

/// One mutated input: `base` with 1–4 stacked mutations (a splice takes its tail from one of
/// `seeds`).
pub fn mutate(rng: &mut ChaCha8Rng, base: &[u8], seeds: &[&[u8]], format: Format) -> Vec<u8> {
    let mut out = base.to_vec();
    let n_ops = rng.random_range(1..=4);
    for _ in 0..n_ops {
        out = mutate_once(rng, out, seeds, format);
        out.truncate(MAX_INPUT_LEN);
    }
    out
}

fn mutate_once(rng: &mut ChaCha8Rng, data: Vec<u8>, seeds: &[&[u8]], format: Format) -> Vec<u8> {
    // Half of the mutations are structure-aware where the format has a structure.
    if rng.random_bool(0.5) {
        let structured = match format {
            Format::Json => json_value_op(rng, &data).or_else(|| text_op(rng, &data, false)),
            Format::Xml => text_op(rng, &data, true),
            Format::Hdf5 => Some(inflate_int(rng, data.clone())),
            Format::Safetensors => safetensors_op(rng, &data),
        };
        if let Some(d) = structured {
            return d;
        }
    }
    byte_op(rng, data, seeds)
}

/// A random position in `0..=len`.
fn pos(rng: &mut ChaCha8Rng, len: usize) -> usize {
    rng.random_range(0..=len)
}

fn byte_op(rng: &mut ChaCha8Rng, mut d: Vec<u8>, seeds: &[&[u8]]) -> Vec<u8> {
    let len = d.len();
    match rng.random_range(0..9) {
        0 if len > 0 => {
            let i = rng.random_range(0..len);
            d[i] ^= 1 << rng.random_range(0..8);
        }
        1 if len > 0 => {
            let i = rng.random_range(0..len);
            d[i] = *[0u8, 0xff, 0x7f, 0x80, b'"', b'<', b'{', b'[', b'-']
                .choose(rng)
                .unwrap_or(&0);
        }
        2 => {
            let i = pos(rng, len);
            let n = rng.random_range(1..=16);
            let bytes: Vec<u8> = (0..n).map(|_| rng.random()).collect();
            d.splice(i..i, bytes);
        }
        3 if len > 0 => {
            let i = rng.random_range(0..len);
            let n = rng.random_range(1..=(len - i).min(64));
            d.drain(i..i + n);
        }
        4 if len > 0 => {
            let i = rng.random_range(0..len);
            let n = rng.random_range(1..=(len - i).min(256));
            let chunk = d[i..i + n].to_vec();
            let j = pos(rng, len);
            d.splice(j..j, chunk);
        }
        5 => {
            let i = pos(rng, len);
            d.truncate(i);
        }
        6 => {
            let other = seeds.choose(rng).copied().unwrap_or_default();
            let i = pos(rng, len);
            let j = pos(rng, other.len());
            d.truncate(i);
            d.extend_from_slice(&other[j..]);
        }
        7 => d = write_int(rng, d),
        _ => d = inflate_int(rng, d),
    }
    d
}

/// Writes an interesting integer (1, 2, 4 or 8 bytes, either byte order) at a random offset.
fn write_int(rng: &mut ChaCha8Rng, mut d: Vec<u8>) -> Vec<u8> {
    let width = *[1usize, 2, 4, 8].choose(rng).unwrap_or(&8);
    if d.len() < width {
        return d;
    }
    let v = *INTERESTING_INTS.choose(rng).unwrap_or(&0);
    let bytes = if rng.random_bool(0.8) {
        v.to_le_bytes()
    } else {
        v.to_be_bytes()
    };
    let i = rng.random_range(0..=d.len() - width);
    let src = if bytes[0] == 0 && width < 8 && rng.random_bool(0.5) {
        &bytes[8 - width..]
    } else {
        &bytes[..width]
    };
    d[i..i + width].copy_from_slice(src);
    d
}

/// Finds a small little-endian integer already in the file (a count, a dimension, a length, an
/// offset: 1..=65535 in a 4- or 8-byte word) and makes it huge.
fn inflate_int(rng: &mut ChaCha8Rng, mut d: Vec<u8>) -> Vec<u8> {
    let width = if rng.random_bool(0.7) { 8 } else { 4 };
    if d.len() < width {
        return d;
    }
    for _ in 0..256 {
        let i = rng.random_range(0..=d.len() - width);
        let mut w = [0u8; 8];
        w[..width].copy_from_slice(&d[i..i + width]);
        let v = u64::from_le_bytes(w);
        if !(1..=65535).contains(&v) {
            continue;
        }
        let new = match rng.random_range(0..5) {
            0 => v.saturating_mul(1 << rng.random_range(8..32)),
            1 => 1_000_000_000_000,
            2 => u64::MAX,
            3 => v + 1,
            _ => 0x7fff_ffff_ffff_ffff,
        };
        d[i..i + width].copy_from_slice(&new.to_le_bytes()[..width]);
        return d;
    }
    d
}

/// Text-level operations on JSON or XML: numbers replaced by interesting spellings, deep
/// nesting, lines duplicated or removed, strings replaced.
fn text_op(rng: &mut ChaCha8Rng, data: &[u8], xml: bool) -> Option<Vec<u8>> {
    let text = std::str::from_utf8(data).ok()?;
    let mut out = text.to_string();
    match rng.random_range(0..5) {
        0 => {
            let spans = number_spans(text);
            let &(a, b) = spans.choose(rng)?;
            out.replace_range(a..b, INTERESTING_NUMBERS.choose(rng)?);
        }
        1 => {
            // XML too: glmm-sim refuses nesting deeper than 64 before urdf-rs, whose parse time
            // grew cubically with depth (the hang this harness found; regression test in
            // crates/glmm-sim/tests/urdf_errors.rs).
            let depth = *[64usize, 129, 1000, 20_000, 200_000].choose(rng)?;
            let (open, close) = if xml {
                ("<link name=\"n\">", "</link>")
            } else if rng.random_bool(0.5) {
                ("[", "]")
            } else {
                ("{\"a\":", "}")
            };
            let at = if xml {
                let tags: Vec<usize> = text.match_indices('<').map(|(i, _)| i).collect();
                *tags.choose(rng)?
            } else {
                let values: Vec<usize> = text.match_indices(':').map(|(i, _)| i + 1).collect();
                *values.choose(rng)?
            };
            let mut nest = open.repeat(depth);
            if rng.random_bool(0.5) {
                nest.push_str(if xml { "" } else { "0" });
                nest.push_str(&close.repeat(depth));
            }
            if !xml {
                // Replace the value that followed the colon up to the next comma or brace.
                let end = text[at..]
                    .find([',', '}', ']', '\n'])
                    .map_or(text.len(), |e| at + e);
                out.replace_range(at..end, &nest);
            } else {
                out.insert_str(at, &nest);
            }
        }
        2 => {
            let lines: Vec<&str> = text.split_inclusive('\n').collect();
            let i = rng.random_range(0..lines.len().max(1));
            let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
            if v.is_empty() {
                return None;
            }
            if rng.random_bool(0.5) {
                let times = *[1usize, 2, 10, 1000].choose(rng)?;
                let line = v[i].clone();
                if line.len().saturating_mul(times) > MAX_INPUT_LEN {
                    return None;
                }
                for _ in 0..times {
                    v.insert(i, line.clone());
                }
            } else {
                v.remove(i);
            }
            out = v.concat();
        }
        3 => {
            let quotes: Vec<usize> = text.match_indices('"').map(|(i, _)| i).collect();
            if quotes.len() < 2 {
                return None;
            }
            let k = rng.random_range(0..quotes.len() - 1);
            let (a, b) = (quotes[k] + 1, quotes[k + 1]);
            let long = "A".repeat(10_000);
            let repl = [
                "",
                " ",
                "\u{0}",
                "é\u{202e}",
                "../../../../etc/passwd",
                "package://x/y.stl",
                "1e309",
                "NaN",
                long.as_str(),
            ];
            out.replace_range(a..b, repl.choose(rng)?);
        }
        _ => {
            // Swap two lines (reorders elements / keys).
            let mut v: Vec<&str> = text.split_inclusive('\n').collect();
            if v.len() < 2 {
                return None;
            }
            let (i, j) = (rng.random_range(0..v.len()), rng.random_range(0..v.len()));
            v.swap(i, j);
            out = v.concat();
        }
    }
    Some(out.into_bytes())
}

/// Byte ranges of number literals (`-?[0-9][0-9.eE+-]*`) in `text`.
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts =
            b[i].is_ascii_digit() || (b[i] == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit));
        let boundary = i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        if starts && boundary {
            let s = i;
            i += 1;
            while i < b.len() && (b[i].is_ascii_digit() || b"+-.eE".contains(&b[i])) {
                i += 1;
            }
            spans.push((s, i));
        } else {
            i += 1;
        }
    }
    spans
}

/// Value-level JSON operations: parse, change one node, print (compact or pretty).
fn json_value_op(rng: &mut ChaCha8Rng, data: &[u8]) -> Option<Vec<u8>> {
    let mut v: Value = serde_json::from_slice(data).ok()?;
    mutate_value(rng, &mut v);
    let out = if rng.random_bool(0.5) {
        serde_json::to_vec_pretty(&v)
    } else {
        serde_json::to_vec(&v)
    };
    out.ok()
}

/// Counts the nodes of `v`.
fn n_nodes(v: &Value) -> usize {
    1 + match v {
        Value::Array(a) => a.iter().map(n_nodes).sum(),
        Value::Object(o) => o.values().map(n_nodes).sum(),
        _ => 0,
    }
}

fn mutate_value(rng: &mut ChaCha8Rng, root: &mut Value) {
    let n = n_nodes(root);
    let mut k = rng.random_range(0..n);
    let node = nth_node_mut(root, &mut k);
    let Some(node) = node else { return };
    match rng.random_range(0..8) {
        0 | 1 => {
            let x = *INTERESTING_JSON.choose(rng).unwrap_or(&0.0);
            *node = if rng.random_bool(0.5) && x.fract() == 0.0 && x.abs() < 1.8e19 {
                if x < 0.0 {
                    Value::from(x as i64)
                } else {
                    Value::from(x as u64)
                }
            } else {
                serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)
            };
        }
        2 => {
            *node = Value::from(*INTERESTING_INTS.choose(rng).unwrap_or(&0));
        }
        3 => {
            // Grow an array (or wrap a value in one) a thousandfold.
            let times = *[2usize, 10, 1000, 20_000].choose(rng).unwrap_or(&2);
            // Keep the result within MAX_INPUT_LEN (the inputs are cut to it anyway).
            let fits = |e: &Value, n: usize| {
                serde_json::to_vec(e)
                    .is_ok_and(|b| (b.len() + 1).saturating_mul(n) <= MAX_INPUT_LEN)
            };
            match node {
                Value::Array(a) if !a.is_empty() => {
                    let e = a[rng.random_range(0..a.len())].clone();
                    if fits(&e, times) {
                        a.extend(std::iter::repeat_n(e, times));
                    }
                }
                other => {
                    if fits(other, times.min(1000)) {
                        *other = Value::Array(vec![other.clone(); times.min(1000)]);
                    }
                }
            }
        }
        4 => {
            if let Value::Object(o) = node {
                let keys: Vec<String> = o.keys().cloned().collect();
                if let Some(key) = keys.choose(rng) {
                    o.remove(key);
                }
            } else if let Value::Array(a) = node {
                a.clear();
            }
        }
        5 => {
            *node = match rng.random_range(0..5) {
                0 => Value::Null,
                1 => Value::Bool(true),
                2 => Value::String(String::new()),
                3 => Value::Array(Vec::new()),
                _ => Value::Object(Default::default()),
            };
        }
        6 => {
            if let Value::Object(o) = node {
                o.insert("unknown_field".into(), Value::from(1));
            } else if let Value::String(s) = node {
                s.push_str(&"x".repeat(*[1usize, 100, 100_000].choose(rng).unwrap_or(&1)));
            }
        }
        _ => {
            // A negative or fractional version of a number.
            if let Value::Number(x) = node {
                let f = x.as_f64().unwrap_or(0.0);
                let g = if rng.random_bool(0.5) {
                    -f - 1.0
                } else {
                    f + 0.5
                };
                *node = serde_json::Number::from_f64(g).map_or(Value::Null, Value::Number);
            }
        }
    }
}

/// The `k`-th node of `v` in pre-order.
fn nth_node_mut<'a>(v: &'a mut Value, k: &mut usize) -> Option<&'a mut Value> {
    if *k == 0 {
        return Some(v);
    }
    *k -= 1;
    match v {
        Value::Array(a) => a.iter_mut().find_map(|c| nth_node_mut(c, k)),
        Value::Object(o) => o.values_mut().find_map(|c| nth_node_mut(c, k)),
        _ => None,
    }
}

/// safetensors: mutate the JSON header (or the JSON metadata string inside it) and reassemble,
/// usually with the new header length.
fn safetensors_op(rng: &mut ChaCha8Rng, data: &[u8]) -> Option<Vec<u8>> {
    let n = u64::from_le_bytes(data.get(..8)?.try_into().ok()?) as usize;
    let header = data.get(8..8usize.checked_add(n)?)?;
    let body = &data[8 + n..];
    let new_header = if rng.random_bool(0.5) {
        // The embedded `legible` metadata (a JSON document inside a JSON string).
        let mut h: Value = serde_json::from_slice(header).ok()?;
        let meta = h.get_mut("__metadata__")?.get_mut("legible")?;
        let inner = meta.as_str()?.as_bytes().to_vec();
        let mutated = json_value_op(rng, &inner).or_else(|| text_op(rng, &inner, false))?;
        *meta = Value::String(String::from_utf8(mutated).ok()?);
        serde_json::to_vec(&h).ok()?
    } else {
        json_value_op(rng, header).or_else(|| text_op(rng, header, false))?
    };
    let len = if rng.random_bool(0.9) {
        new_header.len() as u64
    } else {
        n as u64
    };
    let mut out = len.to_le_bytes().to_vec();
    out.extend_from_slice(&new_header);
    out.extend_from_slice(body);
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn same_seed_same_inputs() {
        let seeds: [&[u8]; 2] = [br#"{"a": [1, 2, 3], "b": {"c": 0.5}}"#, b"{\"x\": 7}"];
        let run = |s| {
            let mut rng = ChaCha8Rng::seed_from_u64(s);
            (0..50)
                .map(|i| mutate(&mut rng, seeds[i % 2], &seeds, Format::Json))
                .collect::<Vec<_>>()
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
    }

    #[test]
    fn number_spans_find_numbers_not_names() {
        let t = r#"{"demo_10": 12, "x": -3.5e2, "y": "a1"}"#;
        let found: Vec<&str> = number_spans(t).iter().map(|&(a, b)| &t[a..b]).collect();
        assert_eq!(found, ["12", "-3.5e2"]);
    }
}
