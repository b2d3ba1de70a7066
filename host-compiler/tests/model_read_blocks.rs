//! The DRN and JSON readers read a large file in parallel blocks of states
//! (past 4 MiB): the model and every diagnostic must be those of one
//! sequential read. Small files take the sequential path, so each case
//! here compares a large file with what the model is known to be, and
//! puts faults in the later blocks.

use host_compiler::model::{drn, json, prism, LoadOptions, Mdp, ModelError};

/// The grid world of the benchmarks at side `n` (`n²` states).
fn grid(n: u32) -> Mdp {
    let text = include_str!("../benches/models/grid.prism");
    let consts = LoadOptions::parse_consts(&format!("N={n}")).unwrap();
    prism::compile_str("grid.prism", text, &consts)
        .unwrap()
        .explore(&LoadOptions::default())
        .unwrap()
}

fn options() -> LoadOptions {
    LoadOptions {
        max_states: None,
        ..LoadOptions::default()
    }
}

/// `a == b`, without printing megabytes when not.
fn same_text(a: &str, b: &str) {
    let at = a.bytes().zip(b.bytes()).position(|(x, y)| x != y);
    assert!(
        a == b,
        "the texts differ at byte {at:?} (lengths {} and {})",
        a.len(),
        b.len()
    );
}

/// `a == b` for models, without printing them when not.
fn same_model(a: &Mdp, b: &Mdp) {
    assert!(a == b, "the models differ");
}

/// The message (without the kind's prefix) and line of an error.
fn message_and_line(e: &ModelError) -> (String, usize) {
    let text = e.to_string();
    let message = text
        .split_once(": ")
        .map_or(text.clone(), |(_, m)| m.to_string());
    (message, e.location().map_or(0, |l| l.1))
}

/// Line number (1-based) of the first line of `text` that is `line`,
/// or, for a DRN state line `state N`, that starts the state's line.
fn line_of(text: &str, line: &str) -> usize {
    match line
        .strip_prefix("state ")
        .and_then(|s| s.parse::<u32>().ok())
    {
        Some(s) => text[..state_line(text, s)].matches('\n').count() + 1,
        None => text.lines().position(|l| l == line).unwrap() + 1,
    }
}

/// The offset of the line of DRN state `s` (`state s` and its labels).
fn state_line(text: &str, s: u32) -> usize {
    let key = format!("\nstate {s}");
    let mut from = 0;
    loop {
        let at = from + text[from..].find(&key).unwrap();
        if matches!(text.as_bytes()[at + key.len()], b' ' | b'\n') {
            return at + 1;
        }
        from = at + 1;
    }
}

#[test]
fn a_large_drn_file_reads_as_the_model_it_was_written_from() {
    let mdp = grid(150);
    let text = drn::write(&mdp);
    assert!(
        text.len() > 6 << 20,
        "large enough for blocks: {}",
        text.len()
    );
    let read = drn::load_str("grid.drn", &text, &options()).unwrap();
    same_text(&drn::write(&read), &text);
    // Fractions and a duplicate successor late in the file take the
    // general path inside a block; merging and rescaling apply as in a
    // small file.
    let last = mdp.num_states - 1;
    let at = state_line(&text, last);
    let mut edited = text[..at].to_string();
    edited.push_str(&format!(
        "state {last}\n\taction north\n\t\t{last} : 1/4\n\t\t{last} : 3/4\n"
    ));
    let choices = mdp.num_choices();
    let last_choices = mdp.choices(last).len();
    let edited = edited.replacen(
        &format!("@nr_choices\n{choices}\n"),
        &format!("@nr_choices\n{}\n", choices - last_choices + 1),
        1,
    );
    let read = drn::load_str("grid.drn", &edited, &options()).unwrap();
    assert_eq!(read.num_states, mdp.num_states);
    let cs = read.choices(last);
    assert_eq!(cs.len(), 1);
    let ts = read.transitions(cs.start);
    assert_eq!(read.succ[ts.clone()], [last]);
    assert_eq!(read.prob.get(ts.start), Some(1.0));
    // Everything before the last state is as written.
    let t0 = mdp.choice_trans[mdp.state_choices[last as usize] as usize] as usize;
    assert_eq!(
        read.state_choices[..=last as usize],
        mdp.state_choices[..=last as usize]
    );
    assert_eq!(read.succ[..t0], mdp.succ[..t0]);
    assert!((0..t0).all(|t| read.prob.get(t) == mdp.prob.get(t)));
}

#[test]
fn drn_errors_in_later_blocks_are_the_sequential_ones() {
    let mdp = grid(150);
    let text = drn::write(&mdp);
    let n = mdp.num_states;
    // A state out of order far into the file (in the last block).
    let late = n - 10;
    let at = state_line(&text, late);
    let wrong = format!(
        "{}state {}{}",
        &text[..at],
        late + 1,
        &text[at + format!("state {late}").len()..]
    );
    let e = drn::load_str("grid.drn", &wrong, &options()).unwrap_err();
    assert_eq!(
        message_and_line(&e),
        (
            format!(
                "expected state {late}, found state {} (states must be in order)",
                late + 1
            ),
            line_of(&text, &format!("state {late}"))
        )
    );
    // The state that starts the second block (found as the reader finds
    // it, half way into the model section) out of order: the check that
    // joins the blocks reports it.
    let body = text.find("@model\n").unwrap() + "@model\n".len();
    let guess = body + (text.len() - body) / 2;
    let cut = guess + text[guess..].find("\nstate ").unwrap() + 1;
    let first: u32 = text[cut + 6..]
        .split(|c: char| !c.is_ascii_digit())
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let joined = format!(
        "{}state {}{}",
        &text[..cut],
        first + 1,
        &text[cut + format!("state {first}").len()..]
    );
    let e = drn::load_str("grid.drn", &joined, &options()).unwrap_err();
    assert_eq!(
        message_and_line(&e),
        (
            format!(
                "expected state {first}, found state {} (states must be in order)",
                first + 1
            ),
            line_of(&text, &format!("state {first}"))
        )
    );
    // Two faults: a bad probability early and a state out of order late;
    // the early one is reported.
    let early = 100;
    let at = state_line(&wrong, early);
    let action = at + wrong[at..].find("\taction north\n").unwrap() + "\taction north\n".len();
    let wrong2 = format!("{}\t\t0 : -1\n{}", &wrong[..action], &wrong[action..]);
    let e = drn::load_str("grid.drn", &wrong2, &options()).unwrap_err();
    assert!(e.to_string().contains("probability -1"), "{e}");
    assert_eq!(
        e.location().unwrap().1,
        line_of(&text, &format!("state {early}")) + 2
    );
    // A target beyond the states in the second half.
    let mid = n / 2 + 7;
    let at = state_line(&text, mid);
    let action = at + text[at..].find("\taction north\n").unwrap() + "\taction north\n".len();
    let wrong3 = format!("{}\t\t{n} : 0\n{}", &text[..action], &text[action..]);
    let e = drn::load_str("grid.drn", &wrong3, &options()).unwrap_err();
    assert_eq!(
        message_and_line(&e),
        (
            format!("target state {n} is beyond @nr_states = {n}"),
            line_of(&text, &format!("state {mid}")) + 2
        )
    );
    // States missing at the end: the count is checked after all blocks.
    let cut = state_line(&text, n - 1);
    let e = drn::load_str("grid.drn", &text[..cut], &options()).unwrap_err();
    assert!(e
        .to_string()
        .contains(&format!("@nr_states is {n} but {} states are given", n - 1)));
}

#[test]
fn a_large_json_file_reads_as_the_model_it_was_written_from() {
    let mdp = grid(150);
    let text = json::write(&mdp);
    assert!(
        text.len() > 6 << 20,
        "large enough for blocks: {}",
        text.len()
    );
    let read = json::load_str("grid.json", &text, &options()).unwrap();
    same_model(&read, &mdp);
    // The same file on one line: no line starts a state, so it is read in
    // one block.
    let one_line: String = text.split('\n').collect::<Vec<_>>().join(" ");
    same_model(
        &json::load_str("grid.json", &one_line, &options()).unwrap(),
        &mdp,
    );
    // Lines that start with `[` but inside a state (before an action's
    // entry): every guessed block start is wrong, so the first block reads
    // on to the end.
    let misleading = one_line.replace("]], [[", "]],\n[[");
    assert!(misleading.matches('\n').count() > 1000);
    same_model(
        &json::load_str("grid.json", &misleading, &options()).unwrap(),
        &mdp,
    );
    // An interval late in the file: the flat path gives up and the tree
    // path reads the interval model.
    let last = mdp.num_states - 1;
    let line = text
        .lines()
        .filter(|l| l.starts_with("    ["))
        .nth(last as usize)
        .unwrap();
    let interval = line.replacen(", 0.8]", ", [0.7, 0.9]]", 1);
    assert_ne!(interval, line);
    let edited = text.replacen(line, &interval, 1);
    let read = json::load_str("grid.json", &edited, &options()).unwrap();
    assert!(read.is_interval());
    assert_eq!(read.num_states, mdp.num_states);
}

#[test]
fn json_errors_in_later_blocks_are_the_tree_paths() {
    let mdp = grid(150);
    let text = json::write(&mdp);
    let rows: Vec<&str> = text.lines().filter(|l| l.starts_with("    [")).collect();
    let late = rows[rows.len() - 5];
    // A successor out of range, then a probability sum off 1.
    let n = mdp.num_states;
    let bad_succ = late.replacen(", [[", &format!(", [[{n}, 0.0], ["), 1);
    assert_ne!(bad_succ, late);
    let e =
        json::load_str("grid.json", &text.replacen(late, &bad_succ, 1), &options()).unwrap_err();
    assert!(
        e.to_string()
            .contains(&format!("successor {n} is out of range")),
        "{e}"
    );
    assert_eq!(e.location().unwrap().1, line_of(&text, late));
    let bad_sum = late.replacen(", 0.8]", ", 0.7]", 1);
    let e = json::load_str("grid.json", &text.replacen(late, &bad_sum, 1), &options()).unwrap_err();
    assert!(e.to_string().contains("sum to"), "{e}");
    assert_eq!(e.location().unwrap().1, line_of(&text, late));
    // Valuations are read as flat rows too; a short row is reported by
    // the tree path, booleans are 1 and 0.
    let short = text.replacen("[149, 149]]", "[149]]", 1);
    assert_ne!(short, text);
    let e = json::load_str("grid.json", &short, &options()).unwrap_err();
    assert!(
        e.to_string().contains("a valuation must have 2 values"),
        "{e}"
    );
    let booleans = text.replacen(
        "[[0, 0], [0, 1], [1, 0]",
        "[[false, false], [false, true], [true, false]",
        1,
    );
    assert_ne!(booleans, text);
    same_model(
        &json::load_str("grid.json", &booleans, &options()).unwrap(),
        &mdp,
    );
    // Broken syntax late in the array.
    let broken = late.replacen("]", "}", 1);
    let e = json::load_str("grid.json", &text.replacen(late, &broken, 1), &options()).unwrap_err();
    assert_eq!(e.location().unwrap().1, line_of(&text, late));
}
