//! Every public `simulate` case through `api::simulate::run`, judged by the shared
//! checker's rules (docs/CONVENTIONS.md §6, `compare::check_case`).
//!
//! The cases are the `simulate` lines of `tests/fixtures/public.jsonl` (`fixtures.rs` also
//! runs them through `api::execute` and the batch binary; this test calls the module's own
//! entry and names each failing case).

use pulso::api::Limits;
use pulso::api::simulate::{SimulateRequest, run};
use serde_json::Value;

use crate::compare::check_case;

fn simulate_cases() -> Vec<Value> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/public.jsonl");
    let text = std::fs::read_to_string(path).expect("tests/fixtures/public.jsonl");
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str::<Value>(l).expect("a JSON line"))
        .filter(|c| c["op"] == "simulate")
        .collect()
}

#[test]
fn every_public_simulate_case_through_run() {
    let cases = simulate_cases();
    assert!(
        cases.len() >= 10,
        "expected the simulate cases, found {}",
        cases.len()
    );
    let limits = Limits::default();
    let mut failures = Vec::new();
    for case in &cases {
        let id = case["id"].as_str().unwrap_or("?");
        let req: SimulateRequest = match serde_json::from_value(case["request"].clone()) {
            Ok(r) => r,
            Err(e) => {
                failures.push(format!("{id}: request does not parse: {e}"));
                continue;
            }
        };
        let answer = run(&req, &limits);
        if let Some(want) = case.get("expect_error") {
            let field = want["field"].as_str().unwrap_or("");
            match answer {
                Err(e) if e.field.as_deref().is_some_and(|f| f.ends_with(field)) => {}
                other => {
                    failures.push(format!("{id}: expected an error at {field}, got {other:?}"))
                }
            }
            continue;
        }
        match answer {
            Ok(resp) => {
                let v = serde_json::to_value(&resp).unwrap();
                for e in check_case(case, &v) {
                    failures.push(format!("{id}: {e}"));
                }
            }
            Err(e) => failures.push(format!("{id}: error {e:?}")),
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
