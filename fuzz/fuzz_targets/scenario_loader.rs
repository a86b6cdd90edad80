//! libFuzzer target: the scenario loader and the `--set` applier, as the
//! binary calls them. The input is a scenario text, then `--set` items,
//! separated by NUL bytes. Any panic, or an error message that is too long,
//! carries a raw control character or names neither its file nor a
//! `--set`, is a finding. See the README ("Fuzzing") for how to run it.
#![no_main]

use libfuzzer_sys::fuzz_target;
use stickslip::scenario::load_text;

/// As tests/fuzz_input.rs: origin, field and message, each bounded.
const MAX_MESSAGE: usize = 800;

fuzz_target!(|data: &[u8]| {
    let Ok(input) = std::str::from_utf8(data) else {
        return;
    };
    let mut parts = input.split('\0');
    let text = parts.next().unwrap_or("");
    let set: Vec<String> = parts.take(8).map(str::to_string).collect();
    match load_text(text, "fuzz.json", &set) {
        Ok(scenario) => {
            let json = serde_json::to_string(&scenario).expect("a scenario serialises");
            let again = stickslip::Scenario::from_json_str(&json).expect("reads back");
            assert_eq!(again, scenario, "reads back differently");
        }
        Err(e) => {
            let m = e.to_string();
            assert!(m.chars().count() <= MAX_MESSAGE, "{} characters", m.len());
            assert!(!m.chars().any(char::is_control), "raw control in {m:?}");
            assert!(m.starts_with("fuzz.json: ") || m.starts_with("--set"), "{m:?}");
        }
    }
});
