//! Every kind of bad input gives a diagnostic naming the file, line and
//! column of the construct at fault.

use host_compiler::model::{self, prism, Format, LoadOptions, ModelError};

fn opts() -> LoadOptions {
    LoadOptions::default()
}

/// Renders `e` as the CLI does (graphical, no colours).
fn render(e: &ModelError) -> String {
    let mut out = String::new();
    miette::GraphicalReportHandler::new_themed(miette::GraphicalTheme::unicode_nocolor())
        .render_report(&mut out, e)
        .unwrap();
    out
}

/// Asserts the error's location and that the rendered report shows it.
fn at(e: &ModelError, file: &str, line: usize, col: usize) {
    assert_eq!(
        e.location(),
        Some((file.to_string(), line, col)),
        "{}",
        render(e)
    );
    let shown = render(e);
    assert!(shown.contains(&format!("{file}:{line}:{col}")), "{shown}");
}

fn prism_err(src: &str, options: &LoadOptions) -> ModelError {
    prism::load_str("m.prism", src, options).expect_err("the model must be refused")
}

#[test]
fn syntax_error() {
    let e = prism_err(
        "mdp\nmodule m\n  x : [0..2] init 0;\n  [] x=0 -> (x'=1)\nendmodule\n",
        &opts(),
    );
    assert!(
        matches!(&e, ModelError::Syntax { message, .. } if message.contains("expected `;`")),
        "{e}"
    );
    at(&e, "m.prism", 5, 1);
}

#[test]
fn unexpected_character_and_unknown_function() {
    let e = prism_err(
        "mdp\nmodule m x : [0..2]; [] x=0 -> (x'=1) @ ; endmodule",
        &opts(),
    );
    at(&e, "m.prism", 2, 39);
    let e = prism_err(
        "mdp\nmodule m x : [0..2]; [] x=0 -> (x'=sqrt(x)); endmodule",
        &opts(),
    );
    assert!(e.to_string().contains("unknown function `sqrt`"), "{e}");
}

#[test]
fn undefined_identifier() {
    let e = prism_err(
        "mdp\nmodule m\n  x : [0..2];\n  [] y=0 -> (x'=1);\nendmodule\n",
        &opts(),
    );
    assert!(matches!(&e, ModelError::Undefined { name, .. } if name == "y"));
    at(&e, "m.prism", 4, 6);
}

#[test]
fn type_error() {
    let e = prism_err(
        "mdp\nmodule m\n  x : [0..2];\n  [] x -> (x'=1);\nendmodule\n",
        &opts(),
    );
    assert!(matches!(&e, ModelError::Type { .. }), "{e}");
    at(&e, "m.prism", 4, 6);
}

#[test]
fn out_of_range_update() {
    let e = prism_err(
        "mdp\nmodule m\n  x : [0..2];\n  [] true -> (x'=x+1);\nendmodule\n",
        &opts(),
    );
    let ModelError::OutOfBounds {
        var, value, state, ..
    } = &e
    else {
        panic!("{e}")
    };
    assert_eq!((var.as_str(), *value, state.as_str()), ("x", 3, "(x=2)"));
    at(&e, "m.prism", 4, 14);
}

#[test]
fn division_by_zero() {
    let src = "mdp\nmodule m\n  x : [0..2];\n  [] x<2 -> 1/(1-x) : (x'=x+1) + 1-1/(1-x) : true;\nendmodule\n";
    let e = prism_err(src, &opts());
    let ModelError::DivisionByZero { state, .. } = &e else {
        panic!("{e}")
    };
    assert_eq!(state, "(x=1)");
    at(&e, "m.prism", 4, 15);
    // mod by zero, and in a constant.
    let e = prism_err(
        "mdp\nconst int z = mod(3, 0);\nmodule m x : [0..1]; [] true -> true; endmodule",
        &opts(),
    );
    assert!(matches!(e, ModelError::DivisionByZero { .. }), "{e}");
    at(&e, "m.prism", 2, 22);
}

#[test]
fn negative_probability() {
    let src =
        "mdp\nmodule m\n  x : [0..2];\n  [] x=0 -> -0.5 : (x'=1) + 1.5 : (x'=2);\nendmodule\n";
    let e = prism_err(src, &opts());
    assert!(
        matches!(&e, ModelError::BadProbability { message, .. } if message.contains("-0.5")),
        "{e}"
    );
    at(&e, "m.prism", 4, 3);
}

#[test]
fn probabilities_not_summing_to_one() {
    let src = "mdp\nconst double p = 0.3;\nmodule m\n  x : [0..2];\n  [] x=0 -> p : (x'=1) + p : (x'=2);\n  [] x>0 -> true;\nendmodule\n";
    let e = prism_err(src, &opts());
    let ModelError::BadProbability { message, state, .. } = &e else {
        panic!("{e}")
    };
    assert!(message.contains("sum to 0.6"), "{message}");
    assert_eq!(state, "(x=0)");
    at(&e, "m.prism", 5, 3);
    // Within 1e-9 is accepted.
    let ok = "mdp\nmodule m\n  x : [0..2];\n  [] x=0 -> 0.3333333333 : (x'=1) + 0.6666666667 : (x'=2);\n  [] x>0 -> true;\nendmodule\n";
    assert!(prism::load_str("m.prism", ok, &opts()).is_ok());
}

#[test]
fn deadlocks_are_reported_or_fixed() {
    let src =
        "mdp\nmodule m\n  x : [0..2];\n  [go] x<2 -> (x'=x+1);\nendmodule\nlabel \"end\" = x=2;\n";
    let e = prism_err(src, &opts());
    assert!(
        matches!(&e, ModelError::Deadlock { state, .. } if state == "(x=2)"),
        "{e}"
    );
    at(&e, "m.prism", 1, 1);
    assert!(render(&e).contains("--fix-deadlocks"));
    let fixed = LoadOptions {
        fix_deadlocks: true,
        ..opts()
    };
    let mdp = prism::load_str("m.prism", src, &fixed).unwrap();
    assert_eq!(
        (mdp.num_states, mdp.num_choices(), mdp.num_transitions()),
        (3, 3, 3)
    );
    let dead = mdp.label("deadlock").unwrap();
    assert_eq!(dead.count(), 1);
    assert!(dead.contains(2));
    let c = mdp.choices(2).start;
    assert_eq!(mdp.succ[mdp.transitions(c)][..], [2]);
    assert_eq!(mdp.action_names[mdp.choice_action[c] as usize], "");
}

#[test]
fn too_many_states() {
    let src =
        "mdp\nmodule m\n  x : [0..100];\n  [] x<100 -> (x'=x+1);\n  [] x=100 -> true;\nendmodule\n";
    let limited = LoadOptions {
        max_states: Some(50),
        ..opts()
    };
    let e = prism_err(src, &limited);
    assert!(
        matches!(e, ModelError::TooManyStates { limit: 50, .. }),
        "{e}"
    );
    at(&e, "m.prism", 1, 1);
    let enough = LoadOptions {
        max_states: Some(101),
        ..opts()
    };
    assert_eq!(
        prism::load_str("m.prism", src, &enough).unwrap().num_states,
        101
    );
}

#[test]
fn constants_from_the_command_line() {
    let src = "mdp\nconst int N;\nmodule m\n  x : [0..N];\n  [] x<N -> (x'=x+1);\n  [] x=N -> true;\nendmodule\n";
    let e = prism_err(src, &opts());
    assert!(matches!(&e, ModelError::MissingConstant { name, .. } if name == "N"));
    at(&e, "m.prism", 2, 1);
    let with = |c: &str| LoadOptions {
        consts: LoadOptions::parse_consts(c).unwrap(),
        ..opts()
    };
    assert_eq!(
        prism::load_str("m.prism", src, &with("N=7"))
            .unwrap()
            .num_states,
        8
    );
    let e = prism_err(src, &with("N=x"));
    assert!(matches!(e, ModelError::BadConstantValue { .. }), "{e}");
    at(&e, "m.prism", 2, 1);
    let e = prism_err(src, &with("N=2,M=3"));
    assert!(matches!(&e, ModelError::UnknownConstant { name } if name == "M"));
    assert!(LoadOptions::parse_consts("N").is_err());
}

#[test]
fn invalid_declarations() {
    let cases = [
        ("mdp\nmodule m\n  x : [3..1];\n  [] true -> true;\nendmodule\n", 3, 3, "empty"),
        ("mdp\nmodule m\n  x : [0..1];\n  [] true -> (x'=0) & (x'=1);\nendmodule\n", 4, 23, "assigned twice"),
        ("mdp\nmodule a\n  x : [0..1];\n  [] true -> true;\nendmodule\nmodule b\n  y : [0..1];\n  [] true -> (x'=1);\nendmodule\n", 8, 14, "cannot write"),
        ("mdp\nmodule a\n  x : [0..1];\n  [] true -> true;\nendmodule\nmodule b = a [y=z] endmodule\n", 6, 1, "renaming must give a new name"),
        ("mdp\nformula f = g;\nformula g = f;\nmodule a\n  x : [0..1];\n  [] f -> true;\nendmodule\n", 3, 13, "itself"),
    ];
    for (src, line, col, what) in cases {
        let e = prism_err(src, &opts());
        assert!(e.to_string().contains(what), "{what}: {e}");
        at(&e, "m.prism", line, col);
    }
}

#[test]
fn unsupported_model_type() {
    let e = prism_err(
        "ctmc\nmodule m x : [0..1]; [] true -> 1 : true; endmodule",
        &opts(),
    );
    assert!(e.to_string().contains("not supported"), "{e}");
    at(&e, "m.prism", 1, 1);
}

#[test]
fn drn_errors() {
    let head = "@type: MDP\n@parameters\n\n@nr_states\n2\n@nr_choices\n2\n@model\n";
    let load = |body: &str| {
        model::load_str(Format::Drn, "m.drn", &format!("{head}{body}"), &opts())
            .expect_err("the model must be refused")
    };
    let e = load(
        "state 0 init\n\taction a\n\t\t1 : 0.5\n\t\t0 : 0.4\nstate 1\n\taction a\n\t\t1 : 1\n",
    );
    assert!(
        matches!(&e, ModelError::BadProbability { message, .. } if message.contains("0.9")),
        "{e}"
    );
    at(&e, "m.drn", 10, 2);
    let e = load("state 0 init\n\taction a\n\t\t5 : 1\nstate 1\n\taction a\n\t\t1 : 1\n");
    assert!(e.to_string().contains("beyond"), "{e}");
    at(&e, "m.drn", 11, 3);
    let e = load("state 0 init\n\taction a\n\t\t1 : 1\nstate 1\n");
    assert!(matches!(e, ModelError::Deadlock { .. }), "{e}");
    at(&e, "m.drn", 12, 1);
    let e = load("state 0 init\n\taction a\n\t\t1 : -1\n");
    assert!(matches!(e, ModelError::BadProbability { .. }), "{e}");
    let e = load("state 1 init\n");
    assert!(e.to_string().contains("expected state 0"), "{e}");
    at(&e, "m.drn", 9, 1);
}

#[test]
fn json_errors() {
    let load = |text: &str| {
        model::load_str(Format::Json, "m.json", text, &opts())
            .expect_err("the model must be refused")
    };
    let e = load("{\n  \"initial\": [0],\n  \"transitions\": [[[[0, 1.0]]],\n}");
    assert!(matches!(e, ModelError::Syntax { .. }), "{e}");
    at(&e, "m.json", 4, 1);
    let e = load("{\"initial\": [0],\n \"transitions\": [[[[0, 0.5], [0, 0.25]]]]}");
    assert!(
        matches!(&e, ModelError::BadProbability { message, .. } if message.contains("0.75")),
        "{e}"
    );
    at(&e, "m.json", 2, 19);
    let e = load("{\"initial\": [0],\n \"transitions\": [[[[3, 1.0]]]]}");
    assert!(e.to_string().contains("out of range"), "{e}");
    at(&e, "m.json", 2, 21);
    let e = load("{\"initial\": [0],\n \"transitions\": [[null]]}");
    assert!(matches!(e, ModelError::Deadlock { .. }), "{e}");
    at(&e, "m.json", 2, 18);
    let e = load("{\"initial\": [0], \"transitions\": [[[[0, 1.0]]]], \"colour\": 1}");
    assert!(e.to_string().contains("unknown field"), "{e}");
}

#[test]
fn unknown_extension_and_missing_file() {
    let e = model::load(std::path::Path::new("model.txt"), &opts()).unwrap_err();
    assert!(matches!(e, ModelError::UnknownFormat { .. }));
    let e = model::load(std::path::Path::new("/nonexistent/model.prism"), &opts()).unwrap_err();
    assert!(matches!(e, ModelError::Io { .. }));
}
