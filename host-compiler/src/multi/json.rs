//! The JSON joint-action game format (specified in `docs/multi-agent.md`).
//!
//! ```json
//! {
//!   "agents": [ { "name": "A", "actions": ["L", "R"] },
//!               { "name": "B", "actions": ["L", "R"] } ],
//!   "initial": [0],
//!   "states": [
//!     { "id": 0, "labels": [], "enabled": { "B": ["L", "R"] },
//!       "transitions": [ { "joint": ["L", "L"], "to": [[1, 1.0]] },
//!                        { "joint": ["R", "R"], "to": 1 } ],
//!       "otherwise": [[2, 1.0]] },
//!     { "id": 1, "transitions": [], "otherwise": 1 },
//!     { "id": 2, "labels": ["crash"], "otherwise": 2 }
//!   ]
//! }
//! ```
//!
//! * `enabled` (optional, per agent name) restricts an agent's actions in a
//!   state; agents not listed may play all their actions.
//! * Every joint action of the enabled sets needs a distribution: listed in
//!   `transitions` (each at most once) or given by `otherwise`.
//! * `to` is a state id (probability 1) or a list of `[id, probability]`.

use std::collections::HashMap;

use miette::{NamedSource, SourceSpan};
use serde::Deserialize;

use super::game::{Agent, Game, GameBuilder, MAX_AGENT_ACTIONS};
use super::MultiError;

/// Why a JSON game file was refused.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
#[error("{message}")]
#[diagnostic(code(shieldc::multi::json))]
pub struct JsonError {
    /// What is wrong.
    pub message: String,
    /// The file.
    #[source_code]
    pub src: NamedSource<String>,
    /// Where (the start of the file for semantic errors).
    #[label("here")]
    pub span: SourceSpan,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    agents: Vec<JAgent>,
    initial: Vec<u64>,
    states: Vec<JState>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct JAgent {
    name: String,
    actions: Vec<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct JState {
    id: u64,
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    labels: Vec<String>,
    #[serde(default)]
    enabled: HashMap<String, Vec<String>>,
    #[serde(default)]
    transitions: Vec<JTrans>,
    #[serde(default)]
    otherwise: Option<Target>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct JTrans {
    joint: Vec<String>,
    to: Target,
}

/// A transition's target: one state, or a distribution `[[id, p], ...]`.
///
/// Read through a JSON value rather than `#[serde(untagged)]`: an untagged
/// enum buffers numbers, and with serde_json's `arbitrary_precision`
/// feature (which a workspace build can switch on through another crate's
/// dependency) a buffered number no longer matches `f64`, so valid games
/// were refused depending on how the binary was built.
#[derive(Debug, Clone, Deserialize)]
#[serde(try_from = "serde_json::Value")]
enum Target {
    One(u64),
    Dist(Vec<(u64, f64)>),
}

impl TryFrom<serde_json::Value> for Target {
    type Error = String;

    fn try_from(v: serde_json::Value) -> Result<Self, String> {
        const EXPECTED: &str = "a target is a state id or a list of [state id, probability] pairs";
        if let Some(id) = v.as_u64() {
            return Ok(Target::One(id));
        }
        let items = v.as_array().ok_or_else(|| EXPECTED.to_string())?;
        items
            .iter()
            .map(|pair| match pair.as_array().map(Vec::as_slice) {
                Some([id, p]) => match (id.as_u64(), p.as_f64()) {
                    (Some(id), Some(p)) => Ok((id, p)),
                    _ => Err(EXPECTED.to_string()),
                },
                _ => Err(EXPECTED.to_string()),
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Target::Dist)
    }
}

/// Parses a JSON game; `name` is the file name for diagnostics.
pub fn parse(name: &str, text: &str) -> Result<Game, MultiError> {
    let err = |message: String, offset: usize| {
        MultiError::Json(Box::new(JsonError {
            message,
            src: NamedSource::new(name, text.to_string()),
            span: SourceSpan::from((offset.min(text.len()), 0)),
        }))
    };
    serde_json::from_str::<NoDuplicateKeys>(text).map_err(|e| {
        let offset = line_col_offset(text, e.line(), e.column());
        err(format!("invalid game file: {e}"), offset)
    })?;
    let file: File = serde_json::from_str(text).map_err(|e| {
        let offset = line_col_offset(text, e.line(), e.column());
        err(format!("invalid game file: {e}"), offset)
    })?;
    build(file).map_err(|e| {
        let (offset, len) = e.at.as_ref().map_or((0, 0), |a| a.find(text));
        MultiError::Json(Box::new(JsonError {
            message: e.message,
            src: NamedSource::new(name, text.to_string()),
            span: SourceSpan::from((offset.min(text.len()), len)),
        }))
    })
}

/// A semantic error of [`build`], with the string value it is about when
/// there is one (the parsed file keeps no spans, so the span is found by
/// searching the text for that string).
struct BuildError {
    message: String,
    at: Option<Needle>,
}

impl From<String> for BuildError {
    fn from(message: String) -> Self {
        BuildError { message, at: None }
    }
}

/// The `nth` (from 0) occurrence of the JSON string `value` after the
/// first occurrence of the JSON string `after`.
struct Needle {
    after: String,
    value: String,
    nth: usize,
}

impl Needle {
    /// The byte offset and length of the occurrence, or the start of the
    /// file when it is not found (as written with escapes, say).
    fn find(&self, text: &str) -> (usize, usize) {
        let quote = |s: &str| serde_json::to_string(s).unwrap_or_default();
        let (after, value) = (quote(&self.after), quote(&self.value));
        let base = text.find(&after).map_or(0, |i| i + after.len());
        text[base..]
            .match_indices(&value)
            .nth(self.nth)
            .map_or((0, 0), |(i, _)| (base + i, value.len()))
    }
}

/// Byte offset of a 1-based line and column.
fn line_col_offset(text: &str, line: usize, column: usize) -> usize {
    let start: usize = text
        .split_inclusive('\n')
        .take(line.saturating_sub(1))
        .map(str::len)
        .sum();
    start + column.saturating_sub(1)
}

/// The separator of joint action names in centralised tables
/// ([`super::coalition::Coalition::tuple_name`]): refused inside agent
/// action names, so that two joint actions never get the same name.
pub const JOINT_SEPARATOR: char = '|';

fn build(file: File) -> Result<Game, BuildError> {
    check_action_names(&file.agents)?;
    build_game(file).map_err(BuildError::from)
}

/// Refuses an agent's action listed twice or containing
/// [`JOINT_SEPARATOR`], and agent and action names with control or
/// invisible characters (`crate::names`), pointing at the name.
fn check_action_names(agents: &[JAgent]) -> Result<(), BuildError> {
    for a in agents {
        let mut seen = std::collections::HashSet::new();
        if let Some(dup) = a.actions.iter().find(|x| !seen.insert(*x)) {
            return Err(BuildError {
                message: format!("agent `{}` lists action `{dup}` twice", a.name),
                at: Some(Needle {
                    after: a.name.clone(),
                    value: dup.clone(),
                    nth: 1,
                }),
            });
        }
        for name in std::iter::once(&a.name).chain(&a.actions) {
            if let Some(why) = crate::names::refusal("name", name) {
                return Err(BuildError {
                    message: why,
                    // The agent's name after the `agents` key, an action
                    // after its agent's name.
                    at: Some(Needle {
                        after: if name == &a.name {
                            "agents".into()
                        } else {
                            a.name.clone()
                        },
                        value: name.clone(),
                        nth: 0,
                    }),
                });
            }
        }
        if let Some(bad) = a.actions.iter().find(|x| x.contains(JOINT_SEPARATOR)) {
            return Err(BuildError {
                message: format!(
                    "agent `{}` has action `{bad}`, whose `{JOINT_SEPARATOR}` is the separator of \
                     joint action names",
                    a.name
                ),
                at: Some(Needle {
                    after: a.name.clone(),
                    value: bad.clone(),
                    nth: 0,
                }),
            });
        }
    }
    Ok(())
}

fn build_game(file: File) -> Result<Game, String> {
    if file.agents.is_empty() {
        return Err("the game has no agents".into());
    }
    let mut agent_index = HashMap::new();
    for (i, a) in file.agents.iter().enumerate() {
        if a.actions.is_empty() || a.actions.len() > MAX_AGENT_ACTIONS {
            return Err(format!(
                "agent `{}` has {} actions (1 to {MAX_AGENT_ACTIONS})",
                a.name,
                a.actions.len()
            ));
        }
        if agent_index.insert(a.name.clone(), i).is_some() {
            return Err(format!("agent `{}` is declared twice", a.name));
        }
    }
    let mut index = HashMap::new();
    for (k, st) in file.states.iter().enumerate() {
        if index.insert(st.id, k as u32).is_some() {
            return Err(format!("state id {} is declared twice", st.id));
        }
    }
    let ns = u32::try_from(file.states.len()).map_err(|_| "too many states".to_string())?;
    if ns == 0 {
        return Err("the game has no states".into());
    }
    let lookup = |id: u64, what: &str| {
        index
            .get(&id)
            .copied()
            .ok_or_else(|| format!("{what} refers to state id {id}, which is not declared"))
    };
    let agents: Vec<Agent> = file
        .agents
        .iter()
        .map(|a| Agent {
            name: a.name.clone(),
            actions: a.actions.clone(),
        })
        .collect();
    let n = agents.len();
    let action_of = |i: usize, name: &str| {
        agents[i]
            .actions
            .iter()
            .position(|x| x == name)
            .map(|a| a as u8)
            .ok_or_else(|| format!("agent `{}` has no action `{name}`", agents[i].name))
    };
    let dist = |t: &Target, st: u64| -> Result<Vec<(u32, f64)>, String> {
        let what = format!("a transition of state {st}");
        let d = match t {
            Target::One(id) => vec![(lookup(*id, &what)?, 1.0)],
            Target::Dist(v) => v
                .iter()
                .map(|&(id, p)| Ok((lookup(id, &what)?, p)))
                .collect::<Result<Vec<_>, String>>()?,
        };
        if d.iter().any(|&(_, p)| !(p > 0.0 && p <= 1.0)) {
            return Err(format!("{what} has a probability outside (0, 1]"));
        }
        let sum: f64 = d.iter().map(|&(_, p)| p).sum();
        if !crate::model::distribution::sums_to_one(sum) {
            return Err(format!("{what} has probabilities summing to {sum}"));
        }
        Ok(d)
    };

    let mut b = GameBuilder::new(agents.clone(), ns);
    for st in &file.states {
        let mut enabled: Vec<u32> = agents
            .iter()
            .map(|a| {
                if a.actions.len() == 32 {
                    u32::MAX
                } else {
                    (1u32 << a.actions.len()) - 1
                }
            })
            .collect();
        for (agent, acts) in &st.enabled {
            let i = *agent_index
                .get(agent)
                .ok_or_else(|| format!("state {}: `{agent}` is not an agent", st.id))?;
            let mut m = 0u32;
            for a in acts {
                m |= 1 << action_of(i, a)?;
            }
            if m == 0 {
                return Err(format!(
                    "state {}: agent `{agent}` must have an enabled action",
                    st.id
                ));
            }
            enabled[i] = m;
        }
        let mut listed: HashMap<Vec<u8>, Vec<(u32, f64)>> = HashMap::new();
        for t in &st.transitions {
            if t.joint.len() != n {
                return Err(format!(
                    "state {}: a joint action needs {n} components, got {}",
                    st.id,
                    t.joint.len()
                ));
            }
            let joint = t
                .joint
                .iter()
                .enumerate()
                .map(|(i, a)| action_of(i, a))
                .collect::<Result<Vec<u8>, String>>()?;
            for (i, &a) in joint.iter().enumerate() {
                if (enabled[i] >> a) & 1 == 0 {
                    return Err(format!(
                        "state {}: action `{}` of `{}` is not enabled there",
                        st.id, t.joint[i], agents[i].name
                    ));
                }
            }
            if listed.insert(joint, dist(&t.to, st.id)?).is_some() {
                return Err(format!(
                    "state {}: joint action ({}) is listed twice",
                    st.id,
                    t.joint.join(", ")
                ));
            }
        }
        let otherwise = st.otherwise.as_ref().map(|t| dist(t, st.id)).transpose()?;
        let id = st.id;
        b.state(&enabled, |joint| match listed.get(joint) {
            Some(d) => Ok(d.clone()),
            None => otherwise.clone().ok_or_else(|| {
                MultiError::Malformed(format!(
                    "state {id}: joint action ({}) has no transition and there is no `otherwise`",
                    joint
                        .iter()
                        .zip(&agents)
                        .map(|(&a, ag)| ag.actions[a as usize].as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            }),
        })
        .map_err(|e| e.to_string())?;
    }
    let mut labels: Vec<String> = file
        .states
        .iter()
        .flat_map(|s| s.labels.iter().cloned())
        .collect();
    labels.sort();
    labels.dedup();
    for l in &labels {
        b.label(l, |s| file.states[s as usize].labels.contains(l));
    }
    let initial = file
        .initial
        .iter()
        .map(|&id| lookup(id, "`initial`"))
        .collect::<Result<Vec<_>, _>>()?;
    b.initial(initial);
    b.state_names(
        file.states
            .iter()
            .map(|s| s.name.clone().unwrap_or_else(|| s.id.to_string()))
            .collect(),
    );
    b.finish().map_err(|e| e.to_string())
}

/// A JSON document walked only to refuse duplicate keys in any object.
///
/// JSON leaves the meaning of a repeated key open and readers disagree
/// (serde keeps the last value in a map but refuses it in a struct; jq
/// and Python keep the last), so a reviewer could read another game than
/// the one compiled. serde_json reports the error at the key's line and
/// column.
struct NoDuplicateKeys;

impl<'de> serde::Deserialize<'de> for NoDuplicateKeys {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(NoDuplicateKeys)
    }
}

impl<'de> serde::de::Visitor<'de> for NoDuplicateKeys {
    type Value = NoDuplicateKeys;

    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("a JSON value")
    }

    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
        let mut keys = std::collections::HashSet::new();
        while let Some(key) = map.next_key::<String>()? {
            if !keys.insert(key.clone()) {
                return Err(serde::de::Error::custom(format_args!(
                    "duplicate key \"{key}\" in an object"
                )));
            }
            map.next_value::<NoDuplicateKeys>()?;
        }
        Ok(NoDuplicateKeys)
    }

    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        while seq.next_element::<NoDuplicateKeys>()?.is_some() {}
        Ok(NoDuplicateKeys)
    }

    fn visit_bool<E>(self, _: bool) -> Result<Self::Value, E> {
        Ok(NoDuplicateKeys)
    }
    fn visit_i64<E>(self, _: i64) -> Result<Self::Value, E> {
        Ok(NoDuplicateKeys)
    }
    fn visit_u64<E>(self, _: u64) -> Result<Self::Value, E> {
        Ok(NoDuplicateKeys)
    }
    fn visit_f64<E>(self, _: f64) -> Result<Self::Value, E> {
        Ok(NoDuplicateKeys)
    }
    fn visit_str<E>(self, _: &str) -> Result<Self::Value, E> {
        Ok(NoDuplicateKeys)
    }
    fn visit_unit<E>(self) -> Result<Self::Value, E> {
        Ok(NoDuplicateKeys)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_joint_action_is_reported() {
        let text = r#"{"agents":[{"name":"A","actions":["x","y"]}],"initial":[0],
            "states":[{"id":0,"transitions":[{"joint":["x"],"to":0}]}]}"#;
        let e = parse("t.json", text).unwrap_err().to_string();
        assert!(e.contains("(y) has no transition"), "{e}");
    }

    #[test]
    fn syntax_error_points_into_the_file() {
        let text = "{\n  \"agents\": [,]\n}";
        match parse("t.json", text) {
            Err(MultiError::Json(j)) => assert_eq!(j.span.offset(), 15),
            other => panic!("expected a JSON error, got {other:?}"),
        }
    }
}
