//! `index.json`, the UMB index: format version, the transition system's
//! kind and counts, the probability type, the atomic propositions and the
//! state valuations. Parsed into [`Index`] with every field the reader
//! relies on checked, and written by [`to_json`].

use serde::de::{MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use serde_json::{json, Map, Value};

use super::Fail;

/// The format version shieldc reads and writes (`format-version`).
pub const FORMAT_VERSION: u64 = 0;
/// The format revision shieldc writes (`format-revision`; any is read).
pub const FORMAT_REVISION: u64 = 1;

/// The widest rational (interval) read, in bits; its numerators and
/// denominators must fit 64 bits anyway.
pub const MAX_RATIONAL_BITS: u64 = 4096;

/// The type of the branch probabilities (`branch-probability-type`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProbType {
    /// `double` (64 bits).
    Double,
    /// `double-interval` (128 bits: lower, then upper bound).
    DoubleInterval,
    /// `rational` of `bits` bits (numerator, then denominator).
    Rational {
        /// The size in bits (a multiple of 128).
        bits: u64,
    },
    /// `rational-interval` of `bits` bits (two rationals).
    RationalInterval {
        /// The size in bits (a multiple of 256).
        bits: u64,
    },
}

impl ProbType {
    /// Bytes per value.
    pub fn bytes(self) -> u64 {
        match self {
            ProbType::Double => 8,
            ProbType::DoubleInterval => 16,
            ProbType::Rational { bits } | ProbType::RationalInterval { bits } => bits / 8,
        }
    }

    /// Whether the values are intervals.
    pub fn is_interval(self) -> bool {
        matches!(
            self,
            ProbType::DoubleInterval | ProbType::RationalInterval { .. }
        )
    }
}

/// An atomic proposition of the index (`annotations.aps`): a state label.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ap {
    /// The identifier (the folder `annotations/aps/<id>/`).
    pub id: String,
    /// The label's name: the alias, else the identifier.
    pub name: String,
}

/// One entry of a valuation class: padding or a variable.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Field {
    /// Bits to skip.
    Padding(u64),
    /// A variable of `bits` bits (`1 ≤ bits ≤ 64`).
    Var {
        /// The variable's name.
        name: String,
        /// Two's complement (`int`) or not (`uint`, `bool`).
        signed: bool,
        /// Its size in bits.
        bits: u64,
        /// Added to the stored value.
        offset: i64,
    },
}

/// The state valuations of the index, when shieldc can read them: one
/// class of `int`, `uint` and `bool` variables (no strings, no optional
/// values).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StateValuations {
    /// The class's fields in order (least significant bits first).
    pub fields: Vec<Field>,
    /// Bytes per state.
    pub bytes: u64,
}

/// The parsed index.
#[derive(Debug, Clone, PartialEq)]
pub struct Index {
    /// `#players`: 0 (DTMC) or 1 (MDP).
    pub players: u64,
    /// `#states`.
    pub states: u64,
    /// `#initial-states`.
    pub initial_states: u64,
    /// `#choices`.
    pub choices: u64,
    /// `#choice-actions`.
    pub choice_actions: u64,
    /// `#branches`.
    pub branches: u64,
    /// The branch probability type.
    pub prob: ProbType,
    /// The atomic propositions on states, in the index's order.
    pub aps: Vec<Ap>,
    /// The state valuations, if the index has some shieldc reads.
    pub valuations: Option<StateValuations>,
}

/// The index member's name.
pub const MEMBER: &str = "index.json";

fn bad(message: impl Into<String>) -> Fail {
    Fail::new(message).member(MEMBER)
}

/// A non-negative integer field `key` of `obj` (`at` names `obj`).
fn count(obj: &Map<String, Value>, key: &str, at: &str) -> Result<u64, Fail> {
    match obj.get(key) {
        Some(v) => v.as_u64().ok_or_else(|| {
            bad(format!(
                "{at}\"{key}\" must be a non-negative integer, not {v}"
            ))
        }),
        None => Err(bad(format!("{at}\"{key}\" is missing"))),
    }
}

/// An optional count: 0 when absent.
fn count_or_zero(obj: &Map<String, Value>, key: &str, at: &str) -> Result<u64, Fail> {
    if obj.contains_key(key) {
        count(obj, key, at)
    } else {
        Ok(0)
    }
}

/// A `Type` object: `(type, size)` with the size defaulted.
fn type_of(v: &Value, at: &str) -> Result<(String, u64), Fail> {
    let obj = v.as_object().ok_or_else(|| {
        bad(format!(
            "{at} must be an object {{\"type\": ..., \"size\": ...}}"
        ))
    })?;
    let ty = obj
        .get("type")
        .and_then(Value::as_str)
        .ok_or_else(|| bad(format!("{at}: \"type\" must be a string")))?
        .to_string();
    let default = match ty.as_str() {
        "bool" => 1,
        "int" | "uint" | "double" | "string" => 64,
        "int-interval" | "uint-interval" | "double-interval" | "rational" => 128,
        "rational-interval" => 256,
        other => return Err(bad(format!("{at}: unknown type \"{other}\""))),
    };
    let size = match obj.get("size") {
        None => default,
        Some(s) => s.as_u64().filter(|&s| s >= 1).ok_or_else(|| {
            bad(format!(
                "{at}: \"size\" must be a positive integer, not {s}"
            ))
        })?,
    };
    Ok((ty, size))
}

/// The branch probability type.
fn prob_type(v: &Value) -> Result<ProbType, Fail> {
    let at = "transition-system.branch-probability-type";
    let (ty, size) = type_of(v, at)?;
    let wrong = |need: &str| bad(format!("{at}: a {ty} has {need} bits, not {size}"));
    match ty.as_str() {
        "double" if size == 64 => Ok(ProbType::Double),
        "double" => Err(wrong("64")),
        "double-interval" if size == 128 => Ok(ProbType::DoubleInterval),
        "double-interval" => Err(wrong("128")),
        "rational" | "rational-interval" if size > MAX_RATIONAL_BITS => Err(bad(format!(
            "{at}: a {ty} of {size} bits is not supported (at most {MAX_RATIONAL_BITS})"
        ))),
        "rational" if size.is_multiple_of(128) => Ok(ProbType::Rational { bits: size }),
        "rational" => Err(wrong("a multiple of 128")),
        "rational-interval" if size.is_multiple_of(256) => {
            Ok(ProbType::RationalInterval { bits: size })
        }
        "rational-interval" => Err(wrong("a multiple of 256")),
        other => Err(bad(format!(
            "{at}: probabilities of type \"{other}\" are not supported \
             (double, rational, double-interval or rational-interval)"
        ))),
    }
}

/// Parses and checks the index text.
pub fn parse(text: &[u8]) -> Result<Index, Fail> {
    let root: Value =
        serde_json::from_slice(text).map_err(|e| bad(format!("not valid JSON: {e}")))?;
    let root = root
        .as_object()
        .ok_or_else(|| bad("the index must be a JSON object"))?;
    let version = count(root, "format-version", "")?;
    if version != FORMAT_VERSION {
        return Err(bad(format!(
            "format version {version} is not supported (shieldc reads UMB format version {FORMAT_VERSION})"
        )));
    }
    count(root, "format-revision", "")?;
    let ts = root
        .get("transition-system")
        .and_then(Value::as_object)
        .ok_or_else(|| bad("\"transition-system\" is missing or not an object"))?;
    let at = "transition-system.";
    let time = ts
        .get("time")
        .and_then(Value::as_str)
        .ok_or_else(|| bad(format!("{at}\"time\" is missing or not a string")))?;
    match time {
        "discrete" => {}
        "stochastic" | "urgent-stochastic" => {
            return Err(bad(format!(
                "continuous-time models (time \"{time}\": CTMC, CTMDP, MA) are not supported; \
                 shieldc reads discrete-time DTMCs and MDPs"
            )))
        }
        other => return Err(bad(format!("{at}\"time\" is \"{other}\""))),
    }
    let players = count(ts, "#players", at)?;
    if players > 1 {
        return Err(bad(format!(
            "games ({players} players) are not supported; shieldc reads DTMCs (0 players) and MDPs (1 player)"
        )));
    }
    let states = count(ts, "#states", at)?;
    if states == 0 {
        return Err(bad(format!(
            "{at}\"#states\" is 0 (a model has at least one state)"
        )));
    }
    let initial_states = count(ts, "#initial-states", at)?;
    if initial_states > states {
        return Err(bad(format!(
            "{at}\"#initial-states\" is {initial_states}, more than the {states} states"
        )));
    }
    let choices = count(ts, "#choices", at)?;
    let choice_actions = count_or_zero(ts, "#choice-actions", at)?;
    let branches = count(ts, "#branches", at)?;
    count_or_zero(ts, "#branch-actions", at)?;
    let observations = count_or_zero(ts, "#observations", at)?;
    if observations > 0 {
        return Err(bad(format!(
            "partially observable models ({observations} observations) are not supported"
        )));
    }
    if ts.contains_key("exit-rate-type") {
        return Err(bad(
            "exit rates (\"exit-rate-type\") are not supported in a discrete-time model",
        ));
    }
    let prob =
        match ts.get("branch-probability-type") {
            Some(v) => prob_type(v)?,
            None if branches == 0 => ProbType::Double,
            None => return Err(bad(
                "the model has no branch probabilities (a labelled transition system or a game); \
                 shieldc reads DTMCs and MDPs",
            )),
        };
    let mut aps = Vec::new();
    if let Some(groups) = root.get("annotations") {
        let groups = groups
            .as_object()
            .ok_or_else(|| bad("\"annotations\" must be an object"))?;
        if let Some(map) = groups.get("aps") {
            if !map.is_object() {
                return Err(bad("\"annotations.aps\" must be an object"));
            }
            // Again, for the order of the propositions (a `Map` sorts).
            let ordered: InOrder =
                serde_json::from_slice(text).map_err(|e| bad(format!("not valid JSON: {e}")))?;
            let list = ordered.annotations.and_then(|a| a.aps).unwrap_or_default();
            for (id, a) in &list.0 {
                aps.push(ap(id, a)?);
            }
        }
    }
    for (i, a) in aps.iter().enumerate() {
        if aps[..i].iter().any(|b| b.name == a.name) {
            return Err(bad(format!(
                "two atomic propositions are called \"{}\"",
                crate::names::display(&a.name)
            )));
        }
    }
    let valuations = root
        .get("valuations")
        .and_then(|v| v.get("states"))
        .and_then(state_valuations);
    Ok(Index {
        players,
        states,
        initial_states,
        choices,
        choice_actions,
        branches,
        prob,
        aps,
        valuations,
    })
}

/// Checks `id` as a member path component: `[0-9a-z_-]+` (the spec's
/// rule), so that it cannot name another member.
fn valid_id(id: &str) -> bool {
    !id.is_empty()
        && id
            .bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_' || b == b'-')
}

/// One atomic proposition.
fn ap(id: &str, a: &Value) -> Result<Ap, Fail> {
    let at = format!("annotations.aps.{id}");
    if !valid_id(id) {
        return Err(bad(format!(
            "the atomic proposition identifier \"{}\" is not of the form [0-9a-z_-]+",
            crate::names::display(id)
        )));
    }
    let obj = a
        .as_object()
        .ok_or_else(|| bad(format!("{at} must be an object")))?;
    let applies: Vec<&str> = obj
        .get("applies-to")
        .and_then(Value::as_array)
        .map(|l| l.iter().filter_map(Value::as_str).collect())
        .unwrap_or_default();
    if applies != ["states"] {
        return Err(bad(format!(
            "{at}: an atomic proposition must apply to states only, not {applies:?}"
        )));
    }
    let (ty, size) = match obj.get("type") {
        Some(t) => type_of(t, &at)?,
        None => return Err(bad(format!("{at}: \"type\" is missing"))),
    };
    if ty != "bool" || size != 1 {
        return Err(bad(format!(
            "{at}: an atomic proposition has type bool of size 1, not {ty} of size {size}"
        )));
    }
    if obj.contains_key("probability-type") {
        return Err(bad(format!(
            "{at}: stochastic atomic propositions are not supported"
        )));
    }
    let name = match obj.get("alias") {
        Some(Value::String(s)) => s.clone(),
        Some(other) => {
            return Err(bad(format!(
                "{at}: \"alias\" must be a string, not {other}"
            )))
        }
        None => id.to_string(),
    };
    if let Some(why) = crate::names::refusal("label name", &name) {
        return Err(bad(format!("{at}: {why}")));
    }
    Ok(Ap {
        id: id.to_string(),
        name,
    })
}

/// The state valuations, if they are of the kind shieldc reads (else
/// `None`: they are informative and left out).
fn state_valuations(v: &Value) -> Option<StateValuations> {
    let obj = v.as_object()?;
    if obj.contains_key("#strings") {
        return None;
    }
    let classes = obj.get("classes")?.as_array()?;
    let [class] = classes.as_slice() else {
        return None;
    };
    let vars = class.get("variables")?.as_array()?;
    let mut fields = Vec::with_capacity(vars.len());
    let mut total = 0u64;
    for var in vars {
        let var = var.as_object()?;
        if let Some(p) = var.get("padding") {
            let p = p.as_u64().filter(|p| (1..=1 << 20).contains(p))?;
            total += p;
            fields.push(Field::Padding(p));
            continue;
        }
        if var.get("is-optional").and_then(Value::as_bool) == Some(true) {
            return None;
        }
        let name = var.get("name")?.as_str()?.to_string();
        // `"type": {"type": "int", "size": 8}` (the schema, as umbi writes
        // it) or `"type": "int", "size": 8` (the specification's example).
        let (ty, size) = match var.get("type")? {
            Value::String(t) => (t.as_str(), var.get("size")),
            Value::Object(t) => (t.get("type")?.as_str()?, t.get("size")),
            _ => return None,
        };
        let default = if ty == "bool" { 1 } else { 64 };
        let bits = match size {
            Some(s) => s.as_u64()?,
            None => default,
        };
        if !(1..=64).contains(&bits) {
            return None;
        }
        let signed = match ty {
            "int" => true,
            "uint" | "bool" => false,
            _ => return None,
        };
        let offset = match var.get("offset") {
            Some(o) => o.as_i64()?,
            None => 0,
        };
        total += bits;
        fields.push(Field::Var {
            name,
            signed,
            bits,
            offset,
        });
    }
    if !total.is_multiple_of(8) || total == 0 {
        return None;
    }
    Some(StateValuations {
        fields,
        bytes: total / 8,
    })
}

/// A JSON object's entries in the file's order.
#[derive(Debug, Default)]
struct Entries(Vec<(String, Value)>);

impl<'de> Deserialize<'de> for Entries {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Entries;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("an object")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut m: A) -> Result<Entries, A::Error> {
                let mut out = Vec::new();
                while let Some((k, v)) = m.next_entry::<String, Value>()? {
                    out.push((k, v));
                }
                Ok(Entries(out))
            }
        }
        d.deserialize_map(V)
    }
}

impl Serialize for Entries {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

/// The atomic propositions of an index, in order.
#[derive(Deserialize)]
struct InOrder {
    annotations: Option<InOrderGroups>,
}

/// See [`InOrder`].
#[derive(Deserialize)]
struct InOrderGroups {
    aps: Option<Entries>,
}

/// The index of a written model.
pub struct Written<'a> {
    /// `#states`.
    pub states: u64,
    /// `#initial-states`.
    pub initial_states: u64,
    /// `#choices`.
    pub choices: u64,
    /// `#choice-actions`.
    pub choice_actions: u64,
    /// `#branches`.
    pub branches: u64,
    /// Interval probabilities (`double-interval`) or exact (`double`).
    pub interval: bool,
    /// The atomic propositions: `(id, name)`.
    pub aps: &'a [(String, String)],
    /// The state valuations' variable names (32-bit `int`s), if any.
    pub valuations: Option<&'a [String]>,
}

/// The index JSON of a written model.
pub fn to_json(w: &Written<'_>) -> Vec<u8> {
    let prob = if w.interval {
        json!({"type": "double-interval", "size": 128})
    } else {
        json!({"type": "double", "size": 64})
    };
    let mut entries = vec![
        ("format-version".to_string(), json!(FORMAT_VERSION)),
        ("format-revision".to_string(), json!(FORMAT_REVISION)),
        (
            "file-data".to_string(),
            json!({"tool": "shieldc", "tool-version": env!("CARGO_PKG_VERSION")}),
        ),
    ];
    let transition_system = json!({
            "time": "discrete",
            "#players": 1,
            "#states": w.states,
            "#initial-states": w.initial_states,
            "#choices": w.choices,
            "#choice-actions": w.choice_actions,
            "#branches": w.branches,
            "#branch-actions": 0,
            "#observations": 0,
            "branch-probability-type": prob,
    });
    entries.push(("transition-system".into(), transition_system));
    let mut annotations = None;
    if !w.aps.is_empty() {
        let aps = Entries(
            w.aps
                .iter()
                .map(|(id, name)| {
                    let ap = json!({
                        "alias": name,
                        "applies-to": ["states"],
                        "type": {"type": "bool", "size": 1},
                    });
                    (id.clone(), ap)
                })
                .collect(),
        );
        entries.push(("annotations".into(), json!({})));
        annotations = Some(aps);
    }
    if let Some(names) = w.valuations {
        let vars: Vec<Value> = names
            .iter()
            .map(|n| json!({"name": n, "type": {"type": "int", "size": 32}}))
            .collect();
        entries.push((
            "valuations".into(),
            json!({"states": {"unique": false, "classes": [{"variables": vars}]}}),
        ));
    }
    /// The root object, with the propositions in the model's order.
    struct Root(Entries, Option<Entries>);
    impl Serialize for Root {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            let mut m = s.serialize_map(Some(self.0 .0.len()))?;
            for (k, v) in &self.0 .0 {
                match (k.as_str(), &self.1) {
                    ("annotations", Some(aps)) => {
                        let mut group = std::collections::BTreeMap::new();
                        group.insert("aps", aps);
                        m.serialize_entry(k, &group)?
                    }
                    _ => m.serialize_entry(k, v)?,
                }
            }
            m.end()
        }
    }
    // Plain JSON values always serialise.
    serde_json::to_vec_pretty(&Root(Entries(entries), annotations)).unwrap_or_default()
}
