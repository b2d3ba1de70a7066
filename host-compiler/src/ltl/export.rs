//! Writing a [`Dfa`] as JSON, HOA (Hanoi Omega-Automata, readable by Spot)
//! and Graphviz DOT.

use std::fmt::Write as _;

use super::classes::Cube;
use super::dfa::Dfa;

/// Largest `states * 2^|AP|` the per-letter JSON table may have.
pub const MAX_JSON_ENTRIES: u64 = 1 << 26;

/// The DFA is too large for the requested format.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
#[error("the JSON table would have {states} states x 2^{aps} letters, more than {max} entries")]
#[diagnostic(
    code(ltl::export_too_large),
    help("the JSON format lists every letter; use `--format hoa`, which labels edges with letter classes")
)]
pub struct TooLarge {
    /// States.
    pub states: u32,
    /// Atomic propositions.
    pub aps: usize,
    /// The limit.
    pub max: u64,
}

/// `{"aps": [...], "states": N, "initial": q, "bad": [...], "delta": [[...], ...]}`:
/// `bad` lists the bad states, `delta[q][letter]` with letter bit `i` iff
/// `aps[i]` holds.
pub fn to_json(dfa: &Dfa) -> Result<String, TooLarge> {
    let k = dfa.aps.len();
    let letters: u64 = 1u64.checked_shl(k as u32).unwrap_or(u64::MAX);
    if k >= 63 || (dfa.num_states as u64).saturating_mul(letters) > MAX_JSON_ENTRIES {
        return Err(TooLarge {
            states: dfa.num_states,
            aps: k,
            max: MAX_JSON_ENTRIES,
        });
    }
    let mut s = String::new();
    let aps = serde_json::to_string(&dfa.aps).unwrap_or_else(|_| "[]".to_string());
    let bad: Vec<u32> = (0..dfa.num_states)
        .filter(|&q| dfa.bad[q as usize])
        .collect();
    let _ = write!(
        s,
        "{{\"aps\": {aps}, \"states\": {}, \"initial\": {}, \"bad\": {:?}, \"delta\": [",
        dfa.num_states, dfa.initial, bad
    );
    // Class of every letter, computed once.
    let class: Vec<u32> = (0..letters).map(|l| dfa.class_of(l)).collect();
    for q in 0..dfa.num_states {
        if q > 0 {
            s.push_str(", ");
        }
        s.push('[');
        for (l, &c) in class.iter().enumerate() {
            if l > 0 {
                s.push(',');
            }
            let _ = write!(s, "{}", dfa.delta[(q * dfa.num_classes + c) as usize]);
        }
        s.push(']');
    }
    s.push_str("]}\n");
    Ok(s)
}

fn quote(s: &str) -> String {
    format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
}

/// The cubes of each `(state, target)` pair, in target order.
fn edges_by_target(dfa: &Dfa, q: u32) -> Vec<(u32, Vec<Cube>)> {
    let mut out: Vec<(u32, Vec<Cube>)> = Vec::new();
    for c in 0..dfa.num_classes {
        let t = dfa.delta[(q * dfa.num_classes + c) as usize];
        let cubes = &dfa.classes.cubes[c as usize];
        match out.iter_mut().find(|(x, _)| *x == t) {
            Some((_, v)) => v.extend_from_slice(cubes),
            None => out.push((t, cubes.clone())),
        }
    }
    for (_, v) in out.iter_mut() {
        super::classes::merge_cubes(v);
    }
    out.sort_by_key(|(t, _)| *t);
    out
}

fn label(
    cubes: &[Cube],
    lit: &dyn Fn(usize, bool) -> String,
    and: &str,
    or: &str,
    t: &str,
) -> String {
    let terms: Vec<String> = cubes
        .iter()
        .map(|&(care, value)| {
            if care == 0 {
                return t.to_string();
            }
            (0..64)
                .filter(|i| care >> i & 1 == 1)
                .map(|i| lit(i, value >> i & 1 == 1))
                .collect::<Vec<_>>()
                .join(and)
        })
        .collect();
    if terms.iter().any(|x| x == t) {
        return t.to_string();
    }
    if terms.len() == 1 {
        terms[0].clone()
    } else {
        terms
            .iter()
            .map(|x| format!("({x})"))
            .collect::<Vec<_>>()
            .join(or)
    }
}

/// HOA v1 with Büchi acceptance on the non-bad states: the ω-language is
/// exactly the formula's (bad states are closed and non-accepting), so
/// `spot.automaton(text)` can be compared with the formula directly.
pub fn to_hoa(dfa: &Dfa, name: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "HOA: v1");
    let _ = writeln!(s, "name: {}", quote(name));
    let _ = writeln!(s, "States: {}", dfa.num_states);
    let _ = writeln!(s, "Start: {}", dfa.initial);
    let aps: Vec<String> = dfa.aps.iter().map(|a| quote(a)).collect();
    let _ = writeln!(
        s,
        "AP: {}{}{}",
        dfa.aps.len(),
        if aps.is_empty() { "" } else { " " },
        aps.join(" ")
    );
    let _ = writeln!(s, "acc-name: Buchi");
    let _ = writeln!(s, "Acceptance: 1 Inf(0)");
    let _ = writeln!(
        s,
        "properties: trans-labels explicit-labels state-acc deterministic complete"
    );
    let _ = writeln!(s, "--BODY--");
    let lit = |i: usize, v: bool| if v { format!("{i}") } else { format!("!{i}") };
    for q in 0..dfa.num_states {
        let acc = if dfa.bad[q as usize] { "" } else { " {0}" };
        let _ = writeln!(s, "State: {q}{acc}");
        for (t, cubes) in edges_by_target(dfa, q) {
            let _ = writeln!(s, "[{}] {t}", label(&cubes, &lit, "&", " | ", "t"));
        }
    }
    let _ = writeln!(s, "--END--");
    s
}

/// Graphviz DOT: bad states red double circles, edges labelled with
/// proposition cubes.
pub fn to_dot(dfa: &Dfa, name: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "digraph monitor {{");
    let _ = writeln!(s, "  label={};", quote(name));
    let _ = writeln!(s, "  rankdir=LR;");
    let _ = writeln!(s, "  node [shape=circle];");
    let _ = writeln!(s, "  init [shape=point];");
    for q in 0..dfa.num_states {
        if dfa.bad[q as usize] {
            let _ = writeln!(
                s,
                "  {q} [shape=doublecircle, color=red, label=\"{q}\\nbad\"];"
            );
        } else {
            let _ = writeln!(s, "  {q};");
        }
    }
    let _ = writeln!(s, "  init -> {};", dfa.initial);
    let lit = |i: usize, v: bool| {
        let n = &dfa.aps[i];
        if v {
            n.clone()
        } else {
            format!("!{n}")
        }
    };
    for q in 0..dfa.num_states {
        for (t, cubes) in edges_by_target(dfa, q) {
            let l = label(&cubes, &lit, " & ", " | ", "true");
            let _ = writeln!(s, "  {q} -> {t} [label={}];", quote(&l));
        }
    }
    let _ = writeln!(s, "}}");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_has_the_specified_shape() {
        let d = crate::ltl::compile("G(a -> X b)").unwrap();
        let v: serde_json::Value = serde_json::from_str(&to_json(&d).unwrap()).unwrap();
        assert_eq!(v["aps"], serde_json::json!(["a", "b"]));
        assert_eq!(v["states"], 3);
        assert_eq!(v["initial"], 0);
        let delta = v["delta"].as_array().unwrap();
        assert_eq!(delta.len(), 3);
        assert!(delta.iter().all(|row| row.as_array().unwrap().len() == 4));
        assert_eq!(v["bad"].as_array().unwrap().len(), 1);
    }

    #[test]
    fn hoa_lists_every_state() {
        let d = crate::ltl::compile("G(a -> X b)").unwrap();
        let h = to_hoa(&d, "G(a -> X b)");
        assert!(h.starts_with("HOA: v1\n"));
        assert_eq!(h.matches("State: ").count(), 3);
        assert!(h.contains("AP: 2 \"a\" \"b\""));
        assert!(to_dot(&d, "x").contains("doublecircle"));
    }
}
