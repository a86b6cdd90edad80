//! Fuzzing the scenario loader and `--set` with generated JSON (issue 11).
//!
//! The inputs are what a hostile but fair user writes: random structure
//! over the real field names, every JSON type, numbers at and beyond the
//! f64 range, NaN and Infinity as tokens and as strings, deep nesting,
//! duplicate keys, control characters, long strings, and texts cut or
//! spliced at random. Through `scenario::load_text` and `scenario::load`
//! (what the binary calls), every input must end in a scenario or in one
//! error line that names its file or `--set`, is bounded in length, and
//! carries no raw control character. Nothing panics; every size is
//! bounded, so nothing hangs. Longer soaks: `PROPTEST_CASES`, and the
//! cargo-fuzz target in `fuzz/`.

mod common;

use proptest::prelude::*;

use stickslip::Scenario;
use stickslip::scenario::{EMBEDDED_ORIGIN, load, load_text};

/// The origin the generated files are read under.
const FILE: &str = "fuzz.json";

/// Longest message accepted: the origin (160), a field (160) and a
/// message (400) with their separators; an input of 50 MB gives no more.
const MAX_MESSAGE: usize = 800;

/// Keys a scenario has, so that generated trees reach deep into the schema.
const KEYS: &[&str] = &[
    "model",
    "masses",
    "m1",
    "m2",
    "piezo",
    "d33",
    "layers",
    "capacitance",
    "resistance",
    "stiffness",
    "damping",
    "damping_form",
    "friction",
    "mu_static",
    "mu_kinetic",
    "mu_static_backward",
    "spring_stiffness",
    "environment",
    "g",
    "incline",
    "load",
    "supports",
    "k1",
    "c3",
    "drive",
    "shape",
    "direction",
    "amplitude",
    "frequency",
    "rise_fraction",
    "cycles",
    "points",
    "initial",
    "x2",
    "v2",
    "solver",
    "engine",
    "method",
    "rtol",
    "atol",
    "max_steps",
    "step_maps",
];

/// Literals a scenario's numbers and names take, and their hostile kin.
const WORDS: &[&str] = &[
    "rigid",
    "compliant",
    "exact",
    "adaptive",
    "pwl",
    "sawtooth",
    "step",
    "backward",
    "relative",
    "elastic",
    "dop853",
    "NaN",
    "Infinity",
    "-Infinity",
    "inf",
    "1e999",
    "1e-400",
    "-0",
    "0.0",
    "1e3",
    "2.5",
    "\u{1b}[31m",
    "\u{0}",
    "\u{7f}",
    "\u{85}",
    "\u{202e}",
    "\n",
    "é",
    "😀",
];

/// Number tokens, some outside what f64 holds, some not JSON at all.
const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "1",
    "1e3",
    "1000.0",
    "2.5",
    "1e-400",
    "-1e-400",
    "0e-999",
    "1e999",
    "-1e999",
    "1.7976931348623157e308",
    "1.8e308",
    "4.9e-324",
    "2e-324",
    "2.2250738585072014e-308",
    "18446744073709551615",
    "18446744073709551616",
    "-9223372036854775809",
    "1e19",
    "0.18e-6",
    "720e-12",
    "NaN",
    "Infinity",
    "-Infinity",
    "01",
    "1.",
    ".5",
    "+1",
    "1e",
];

/// A JSON tree kept as text pieces, so that keys may repeat.
#[derive(Debug, Clone)]
enum Node {
    Raw(String),
    Str(String),
    Array(Vec<Node>),
    Object(Vec<(String, Node)>),
}

fn escape(s: &str) -> String {
    // Sometimes escaped as JSON requires, sometimes raw (invalid JSON).
    serde_json::to_string(s).unwrap()
}

impl Node {
    fn write(&self, raw_strings: bool, out: &mut String) {
        match self {
            Node::Raw(t) => out.push_str(t),
            Node::Str(s) if raw_strings => {
                out.push('"');
                out.push_str(s);
                out.push('"');
            }
            Node::Str(s) => out.push_str(&escape(s)),
            Node::Array(items) => {
                out.push('[');
                for (i, item) in items.iter().enumerate() {
                    if i > 0 {
                        out.push(',');
                    }
                    item.write(raw_strings, out);
                }
                out.push(']');
            }
            Node::Object(entries) => {
                out.push('{');
                for (i, (k, v)) in entries.iter().enumerate() {
                    if i > 0 {
                        out.push(',');
                    }
                    out.push_str(&escape(k));
                    out.push(':');
                    v.write(raw_strings, out);
                }
                out.push('}');
            }
        }
    }
}

fn word() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => proptest::sample::select(WORDS).prop_map(str::to_string),
        2 => proptest::sample::select(KEYS).prop_map(str::to_string),
        1 => "\\PC{0,12}",
        1 => any::<String>().prop_map(|s| s.chars().take(20).collect()),
        1 => (1usize..3000, any::<char>()).prop_map(|(n, c)| c.to_string().repeat(n)),
    ]
}

fn leaf() -> impl Strategy<Value = Node> {
    prop_oneof![
        3 => proptest::sample::select(NUMBERS).prop_map(|t| Node::Raw(t.to_string())),
        3 => any::<f64>().prop_map(|x| Node::Raw(format!("{x:e}"))),
        1 => any::<i64>().prop_map(|x| Node::Raw(x.to_string())),
        1 => proptest::sample::select(&["true", "false", "null"][..])
            .prop_map(|t| Node::Raw(t.to_string())),
        3 => word().prop_map(Node::Str),
    ]
}

fn key() -> impl Strategy<Value = String> {
    prop_oneof![6 => proptest::sample::select(KEYS).prop_map(str::to_string), 1 => word()]
}

fn tree() -> impl Strategy<Value = Node> {
    leaf().prop_recursive(6, 48, 6, |inner| {
        prop_oneof![
            proptest::collection::vec(inner.clone(), 0..4).prop_map(Node::Array),
            // Keys drawn from a small pool, so duplicates are common.
            proptest::collection::vec((key(), inner), 0..6).prop_map(Node::Object),
        ]
    })
}

/// A scenario-like tree: an object with `model` most of the time.
fn document() -> impl Strategy<Value = Node> {
    prop_oneof![
        4 => (proptest::sample::select(&["rigid", "compliant"][..]),
              proptest::collection::vec((key(), tree()), 0..6))
            .prop_map(|(model, mut entries)| {
                entries.insert(0, ("model".to_string(), Node::Str(model.to_string())));
                Node::Object(entries)
            }),
        1 => tree(),
        // Nesting far past the bound, arrays and objects.
        1 => (1usize..5000, any::<bool>()).prop_map(|(depth, object)| {
            let (open, close) = if object { ("{\"drive\":", "}") } else { ("[", "]") };
            Node::Raw(format!("{}0{}", open.repeat(depth), close.repeat(depth)))
        }),
    ]
}

/// Text from a document: written out, then maybe cut or spliced.
fn text() -> impl Strategy<Value = String> {
    (document(), any::<bool>(), 0usize..4, any::<usize>(), word()).prop_map(
        |(doc, raw, edit, at, splice)| {
            let mut s = String::new();
            doc.write(raw && edit == 3, &mut s);
            let mut at = at % (s.len() + 1);
            while !s.is_char_boundary(at) {
                at -= 1;
            }
            match edit {
                1 => s.truncate(at),
                2 => s.insert_str(at, &splice),
                _ => {}
            }
            s
        },
    )
}

fn set_path() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => proptest::collection::vec(key(), 1..4).prop_map(|k| k.join(".")),
        1 => word(),
        1 => (1usize..30_000).prop_map(|n| format!("solver{}.x", ".a".repeat(n))),
        1 => Just("drive..cycles".to_string()),
    ]
}

fn set_item() -> impl Strategy<Value = String> {
    let value = prop_oneof![
        2 => tree().prop_map(|n| {
            let mut s = String::new();
            n.write(false, &mut s);
            s
        }),
        1 => word(),
    ];
    prop_oneof![
        8 => (set_path(), value).prop_map(|(p, v)| format!("{p}={v}")),
        1 => set_path(),
    ]
}

/// Whether `c` would reach the terminal as a control (the loader escapes these).
fn raw_control(c: char) -> bool {
    c.is_control()
        || matches!(c, '\u{2028}' | '\u{2029}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}')
}

/// Checks one outcome: a valid scenario, or an error fit for one line.
fn check(result: Result<Scenario, stickslip::ScenarioError>, origin: &str) -> Result<(), String> {
    match result {
        Ok(s) => {
            s.validate()
                .map_err(|e| format!("accepted, then invalid: {e}"))?;
            // What is accepted reads back the same from its own JSON.
            let again = Scenario::from_json_str(&serde_json::to_string(&s).unwrap())
                .map_err(|e| format!("does not read back: {e}"))?;
            if again != s {
                return Err(format!("read back differently: {s:?} vs {again:?}"));
            }
            Ok(())
        }
        Err(e) => {
            let m = e.to_string();
            let n = m.chars().count();
            if n > MAX_MESSAGE {
                return Err(format!("{n} characters: {}", &m[..m.len().min(2000)]));
            }
            if let Some(c) = m.chars().find(|&c| raw_control(c)) {
                return Err(format!("raw control {c:?} in {m:?}"));
            }
            if !(m.starts_with(&format!("{origin}: ")) || m.starts_with("--set")) {
                return Err(format!("names neither {origin} nor a --set: {m:?}"));
            }
            Ok(())
        }
    }
}

proptest! {
    #![proptest_config(common::cases(3000))]

    #[test]
    fn files_load_or_fail_with_a_bounded_named_message(text in text()) {
        let r = check(load_text(&text, FILE, &[]), FILE);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }

    #[test]
    fn overrides_load_or_fail_with_a_bounded_named_message(
        set in proptest::collection::vec(set_item(), 1..4),
    ) {
        let r = check(load(None, &set), EMBEDDED_ORIGIN);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }

    #[test]
    fn files_and_overrides_together(text in text(), set in proptest::collection::vec(set_item(), 0..3)) {
        let r = check(load_text(&text, FILE, &set), FILE);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }
}

/// The cases the issue quotes, one by one.
#[test]
fn the_quoted_inputs() {
    let err = |text: &str| load_text(text, FILE, &[]).unwrap_err().to_string();
    let e = err(r#"{"model":"rigid","model":"compliant"}"#);
    assert!(e.contains("duplicate key \"model\""), "{e}");
    let e = err(r#"{"model":"rigid","masses":[0.001,0.002]}"#);
    assert!(e.contains("masses") && e.contains("found an array"), "{e}");
    let big = format!(
        "{{\"model\":\"\\u0001\\u001b[31m{}\"}}",
        "x".repeat(50_000_000)
    );
    let e = err(&big);
    assert!(
        e.len() < 300 && e.contains("model") && e.contains('…'),
        "{e}"
    );
    assert!(!e.contains('\u{1b}') && e.contains("\\u{1b}"), "{e}");
    let deep = format!("solver{}.x=1", ".a".repeat(52_000));
    let e = load(None, &[deep]).unwrap_err().to_string();
    assert!(e.starts_with("--set solver.a.a") && e.len() < 400, "{e}");
    let e = err(&format!("{}{}", "[".repeat(200_000), "]".repeat(200_000)));
    assert!(e.contains("nested deeper than 32"), "{e}");
    let e = err(r#"{"model":"rigid","masses":{"m2":1e-400}}"#);
    assert!(e.contains("masses.m2") && e.contains("1e-400"), "{e}");
    let ok = load(None, &["drive.cycles=1e3".into()]).unwrap();
    assert_eq!(ok.drive.cycles, 1000);
}
