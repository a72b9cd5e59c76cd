//! Every case of `tests/fixtures/*.jsonl` through `api::execute` (the path every door uses)
//! and through the `pulso batch` binary, judged by the rules of `check_cases.py`.

use std::io::Write;
use std::process::{Command, Stdio};

use pulso::api::{Limits, Op, Request, execute};
use serde_json::Value;

use crate::compare::{check_case, check_error};

/// Every case of every `.jsonl` file under `tests/fixtures/` (new files are picked up).
pub fn load_cases() -> Vec<Value> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures");
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .expect("tests/fixtures")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "jsonl"))
        .collect();
    files.sort();
    let mut cases = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        for (i, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let v: Value = serde_json::from_str(line)
                .unwrap_or_else(|e| panic!("{}:{}: {e}", f.display(), i + 1));
            cases.push(v);
        }
    }
    assert!(
        cases.len() >= 76,
        "expected the public fixtures, found {} cases",
        cases.len()
    );
    cases
}

fn report(failures: &[String], total: usize) {
    if !failures.is_empty() {
        panic!(
            "{} of {total} cases failed:\n{}",
            failures.len(),
            failures.join("\n")
        );
    }
}

#[test]
fn every_fixture_through_execute() {
    let limits = Limits::default();
    let cases = load_cases();
    let mut failures = Vec::new();
    for case in &cases {
        let id = case["id"].as_str().unwrap();
        let Some(op) = Op::from_name(case["op"].as_str().unwrap()) else {
            failures.push(format!("{id}: unknown op {}", case["op"]));
            continue;
        };
        let req = match Request::from_value(op, case["request"].clone()) {
            Ok(r) => r,
            Err(e) if case.get("expect_error").is_some() => {
                let errs = check_error(case, e.kind.code(), e.field.as_deref());
                if !errs.is_empty() {
                    failures.push(format!("{id}:\n  {}", errs.join("\n  ")));
                }
                continue;
            }
            Err(e) => {
                failures.push(format!("{id}: request rejected: {e:?}"));
                continue;
            }
        };
        match execute(&req, &limits) {
            Err(e) if case.get("expect_error").is_some() => {
                let errs = check_error(case, e.kind.code(), e.field.as_deref());
                if !errs.is_empty() {
                    failures.push(format!("{id}:\n  {}", errs.join("\n  ")));
                }
            }
            Ok(resp) => {
                let v = serde_json::to_value(&resp).unwrap();
                let errs = check_case(case, &v);
                if !errs.is_empty() {
                    failures.push(format!("{id}:\n  {}", errs.join("\n  ")));
                }
            }
            Err(e) => failures.push(format!("{id}: error {e:?}")),
        }
    }
    report(&failures, cases.len());
}

#[test]
fn every_fixture_through_the_batch_binary() {
    let cases = load_cases();
    let mut input = String::new();
    for c in &cases {
        let line = serde_json::json!({"id": c["id"], "op": c["op"], "params": c["request"]});
        input.push_str(&line.to_string());
        input.push('\n');
    }
    let mut child = Command::new(env!("CARGO_BIN_EXE_pulso"))
        .arg("batch")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("spawn pulso batch");
    let mut stdin = child.stdin.take().unwrap();
    let feeder = std::thread::spawn(move || stdin.write_all(input.as_bytes()));
    let out = child.wait_with_output().unwrap();
    feeder.join().unwrap().unwrap();
    assert!(out.status.success());
    let lines: Vec<Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), cases.len(), "one result line per case");
    let mut failures = Vec::new();
    for (case, line) in cases.iter().zip(&lines) {
        let id = case["id"].as_str().unwrap();
        assert_eq!(line["id"], case["id"], "results in input order");
        if case.get("expect_error").is_some() && line["ok"] == Value::Bool(false) {
            let e = &line["error"];
            let errs = check_error(case, e["code"].as_str().unwrap_or(""), e["field"].as_str());
            if !errs.is_empty() {
                failures.push(format!("{id}:\n  {}", errs.join("\n  ")));
            }
            continue;
        }
        if line["ok"] != Value::Bool(true) {
            failures.push(format!("{id}: {}", line["error"]));
            continue;
        }
        let errs = check_case(case, &line["result"]);
        if !errs.is_empty() {
            failures.push(format!("{id}:\n  {}", errs.join("\n  ")));
        }
    }
    report(&failures, cases.len());
}
