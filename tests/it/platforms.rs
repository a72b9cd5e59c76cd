//! `pulso assignment gradescope | prairielearn` on the layouts the platforms prepare
//! (docs/PLATFORMS.md): the cases the example course (tests/it/course.rs) does not reach —
//! missing or odd metadata, a CSV answers file, explicit variables in both PrairieLearn
//! forms, a question that grades one problem, bad params, a missing data.json, an
//! unwritable root, a misconfigured assignment — each with the values of its results file.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use pulso::api::Limits;
use pulso::assignment::{Assignment, render};
use serde_json::{Map, Value, json};

fn assignment_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/course/assignment.toml")
}

fn assignment() -> Assignment {
    Assignment::from_path(&assignment_path(), &Limits::default()).unwrap()
}

/// A fresh directory for one case.
fn root(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("platforms")
        .join(name);
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

fn write(path: &Path, text: &str) {
    fs::create_dir_all(path.parent().unwrap()).unwrap();
    fs::write(path, text).unwrap();
}

/// Runs a platform mode on `root`; returns the exit code and the results file.
fn run(mode: &str, root: &Path, extra: &[&str]) -> (i32, Option<Value>) {
    let out = Command::new(env!("CARGO_BIN_EXE_pulso"))
        .args(["assignment", mode, "--assignment"])
        .arg(assignment_path())
        .arg("--root")
        .arg(root)
        .args(extra)
        .output()
        .unwrap();
    let results = fs::read_to_string(root.join("results/results.json"))
        .ok()
        .map(|t| serde_json::from_str(&t).unwrap());
    (out.status.code().unwrap_or(-1), results)
}

/// The key's answers of `student` (full marks).
fn key_answers(student: &str) -> Value {
    let a = assignment();
    let key = render::key(&a, student, None, &Limits::default()).unwrap();
    render::key_json(student, &key)["answers"].clone()
}

fn metadata(root: &Path, email: &str) {
    write(
        &root.join("submission_metadata.json"),
        &json!({"users": [{"email": email, "id": 1, "name": "A"}]}).to_string(),
    );
}

#[test]
fn gradescope_reads_the_student_from_the_metadata_and_says_when_the_file_disagrees() {
    let r = root("gs-disagree");
    metadata(&r, "ana@uni.example");
    // the answers are ana's; the file says someone else, the metadata wins
    write(
        &r.join("submission/answers.json"),
        &json!({"student": "bob@uni.example", "answers": key_answers("ana@uni.example")})
            .to_string(),
    );
    let (code, res) = run("gradescope", &r, &[]);
    assert_eq!(code, 0);
    let res = res.unwrap();
    assert_eq!(res["score"], 21.0);
    assert_eq!(res["extra_data"]["student"], "ana@uni.example");
    let out = res["output"].as_str().unwrap();
    assert!(
        out.contains(
            "names the student 'bob@uni.example'; graded for the Gradescope account ana@uni.example"
        ),
        "{out}"
    );
    // without `student` at all: the metadata gives it
    write(
        &r.join("submission/answers.json"),
        &json!({"answers": key_answers("ana@uni.example")}).to_string(),
    );
    let (_, res) = run("gradescope", &r, &[]);
    assert_eq!(res.unwrap()["score"], 21.0);
}

#[test]
fn gradescope_without_metadata_grades_the_student_the_file_names() {
    let r = root("gs-nometa");
    write(
        &r.join("submission/hw3/mine.json"),
        &json!({"student": "ana@uni.example", "answers": key_answers("ana@uni.example")})
            .to_string(),
    );
    let (code, res) = run("gradescope", &r, &[]);
    assert_eq!(code, 0);
    let res = res.unwrap();
    assert_eq!(res["score"], 21.0);
    let out = res["output"].as_str().unwrap();
    assert!(
        out.contains("submission_metadata.json cannot be opened: no such file: graded for the student submission/hw3/mine.json names, ana@uni.example"),
        "{out}"
    );
    // and with neither: score 0, and why
    write(
        &r.join("submission/hw3/mine.json"),
        &json!({"answers": key_answers("ana@uni.example")}).to_string(),
    );
    let (code, res) = run("gradescope", &r, &[]);
    assert_eq!(code, 0);
    let res = res.unwrap();
    assert_eq!(res["score"], 0.0);
    assert!(
        res["output"].as_str().unwrap().contains("student"),
        "{}",
        res["output"]
    );
}

#[test]
fn gradescope_reads_a_one_row_csv_export() {
    let r = root("gs-csv");
    metadata(&r, "ana@uni.example");
    let a = key_answers("ana@uni.example");
    let cell = |v: &Value| format!("\"{}\"", v.to_string().replace('"', "\"\""));
    let header = "student,q1.system,q2.system,q3.system,q3.stable,q4.gain_margin_db,q4.phase_margin,q4.stable,q5.info.overshoot,q5.info.peak_time,q5.info.settling_time,q6.kv,q6.errors.ramp";
    let row = [
        "ana@uni.example".to_string(),
        cell(&a["q1"]["system"]),
        cell(&a["q2"]["system"]),
        cell(&a["q3"]["system"]),
        a["q3"]["stable"].to_string(),
        a["q4"]["gain_margin_db"].to_string(),
        a["q4"]["phase_margin"].to_string(),
        a["q4"]["stable"].to_string(),
        a["q5"]["info"]["overshoot"].to_string(),
        a["q5"]["info"]["peak_time"].to_string(),
        a["q5"]["info"]["settling_time"].to_string(),
        a["q6"]["kv"].to_string(),
        // a gap: no ramp error
        String::new(),
    ];
    write(
        &r.join("submission/answers.csv"),
        &format!("{header}\n{}\n", row.join(",")),
    );
    let (code, res) = run("gradescope", &r, &[]);
    assert_eq!(code, 0);
    let res = res.unwrap();
    assert_eq!(res["score"], 19.0, "{}", res["output"]);
    let ramp = res["tests"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["name"] == "q6 /errors/ramp")
        .unwrap();
    assert_eq!(ramp["status"], "failed");
    assert_eq!(ramp["output"], "no answer");
}

#[test]
fn gradescope_with_two_answer_files_and_no_answers_json_says_which() {
    let r = root("gs-two");
    metadata(&r, "ana@uni.example");
    write(&r.join("submission/a.json"), "{}");
    write(&r.join("submission/b.toml"), "");
    let (code, res) = run("gradescope", &r, &[]);
    assert_eq!(code, 0);
    let res = res.unwrap();
    assert_eq!(res["score"], 0.0);
    let out = res["output"].as_str().unwrap();
    assert!(
        out.contains("more than one answers file (a.json, b.toml)"),
        "{out}"
    );
    assert_eq!(res["tests"].as_array().unwrap().len(), 12);
}

#[test]
fn an_unwritable_root_exits_1() {
    let r = root("gs-unwritable");
    metadata(&r, "ana@uni.example");
    // results is a file, so results/results.json cannot be made
    write(&r.join("results"), "not a directory");
    let (code, _) = run("gradescope", &r, &[]);
    assert_eq!(code, 1);
    let (code, _) = run("prairielearn", &r, &[]);
    assert_eq!(code, 1);
}

/// A PrairieLearn job with this data.json.
fn pl_job(name: &str, data: &Value) -> PathBuf {
    let r = root(name);
    write(&r.join("data/data.json"), &data.to_string());
    r
}

#[test]
fn prairielearn_params_are_the_variables() {
    let a = assignment();
    // the variables of a student outside the class, given through params
    let vars: Map<String, Value> = a
        .problems
        .iter()
        .map(|p| {
            (
                p.id.clone(),
                Value::Object(a.variables_for("zoe@uni.example", &p.id).unwrap()),
            )
        })
        .collect();
    let answers = key_answers("zoe@uni.example");
    let r = pl_job(
        "pl-params",
        &json!({"params": vars, "submitted_answers": answers, "variant_seed": 7}),
    );
    let (code, res) = run("prairielearn", &r, &[]);
    assert_eq!(code, 0);
    let res = res.unwrap();
    assert_eq!(res["gradable"], true);
    assert_eq!(res["score"], 1.0, "{}", res["output"]);
    assert!(
        res["output"]
            .as_str()
            .unwrap()
            .contains("(PrairieLearn variant 7)")
    );
    // the same answers with params for another draw: the numbers differ, so do the points
    let other: Map<String, Value> = a
        .problems
        .iter()
        .map(|p| {
            (
                p.id.clone(),
                Value::Object(a.variables_for("yan@uni.example", &p.id).unwrap()),
            )
        })
        .collect();
    assert_ne!(Value::Object(other.clone()), Value::Object(vars));
    let r = pl_job(
        "pl-params-other",
        &json!({"params": other, "submitted_answers": answers}),
    );
    let (_, res) = run("prairielearn", &r, &[]);
    let res = res.unwrap();
    assert_eq!(res["gradable"], true);
    assert!(res["score"].as_f64().unwrap() < 1.0, "{}", res["output"]);
}

#[test]
fn prairielearn_grades_one_problem_with_flat_params_and_flat_answers() {
    // a question on q4 only: params {"K": 8}, answer names q4.phase_margin, ...
    let a = assignment();
    let p = a.problem("q4").unwrap();
    let mut vars = Map::new();
    vars.insert("K".into(), json!(8));
    let reference = pulso::assignment::validate::reference(p, &vars, &Limits::default()).unwrap();
    let submitted = json!({
        "q4.gain_margin_db": reference["gain_margin_db"].to_string(),
        "q4.phase_margin": reference["phase_margin"],
        "q4.stable": "false",
        "_files": []
    });
    let r = pl_job(
        "pl-one",
        &json!({"params": {"K": 8, "display": "L(s) = 8/(s(s+1)(s+5))"}, "submitted_answers": submitted}),
    );
    let (code, res) = run("prairielearn", &r, &["--problem", "q4"]);
    assert_eq!(code, 0);
    let res = res.unwrap();
    assert_eq!(res["gradable"], true, "{res}");
    let names: Vec<&str> = res["tests"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        ["q4 /gain_margin_db", "q4 /phase_margin", "q4 /stable"]
    );
    // K = 8 gives a closed loop that is still stable (K < 30): "false" is the one wrong field
    assert_eq!(reference["stable"], true);
    assert!(
        (res["score"].as_f64().unwrap() - 2.0 / 3.0).abs() < 1e-12,
        "{res}"
    );
    assert_eq!(res["message"], "2 of 3 points.");
    // an unknown --problem is refused, gradable false
    let (code, res) = run("prairielearn", &r, &["--problem", "q9"]);
    assert_eq!(code, 0);
    let res = res.unwrap();
    assert_eq!(res["gradable"], false);
    assert!(
        res["message"]
            .as_str()
            .unwrap()
            .contains("--problem q9 is not a problem of hw3"),
        "{res}"
    );
}

#[test]
fn prairielearn_refuses_what_it_cannot_read_as_not_gradable() {
    let cases: [(&str, Option<Value>, &str); 5] = [
        (
            "pl-nodata",
            None,
            "data/data.json cannot be opened: no such file",
        ),
        (
            "pl-array",
            Some(json!([1, 2])),
            "data/data.json is not a JSON object",
        ),
        (
            "pl-answers",
            Some(json!({"submitted_answers": "q1"})),
            "submitted_answers is not an object",
        ),
        (
            "pl-empty",
            Some(json!({"submitted_answers": {}})),
            "submitted_answers has no answer, and in student/: no answers file",
        ),
        (
            "pl-badparam",
            Some(
                json!({"params": {"q4": {"KK": 2}}, "submitted_answers": {"q4": {"stable": true}}}),
            ),
            "params/q4/KK: problem q4 has no variable 'KK'; its variables: K",
        ),
    ];
    for (name, data, why) in cases {
        let r = root(name);
        if let Some(d) = data {
            write(&r.join("data/data.json"), &d.to_string());
        }
        let (code, res) = run("prairielearn", &r, &[]);
        assert_eq!(code, 0, "{name}");
        let res = res.unwrap();
        assert_eq!(res["gradable"], false, "{name}: {res}");
        let m = res["message"].as_str().unwrap();
        assert!(m.contains(why), "{name}: {m}");
        assert_eq!(res["format_errors"], json!([m]));
        let keys: Vec<&String> = res.as_object().unwrap().keys().collect();
        assert_eq!(keys, ["format_errors", "gradable", "message"], "{name}");
    }
    // a flat answer name that is not problem.field
    let r = pl_job(
        "pl-flatbad",
        &json!({"submitted_answers": {"system": "1/(z-1)"}}),
    );
    let (_, res) = run("prairielearn", &r, &[]);
    let res = res.unwrap();
    assert_eq!(res["gradable"], false);
    assert!(
        res["message"]
            .as_str()
            .unwrap()
            .contains("answer name 'system' is neither"),
        "{res}"
    );
}

#[test]
fn a_misconfigured_assignment_is_reported_as_such_by_both_modes() {
    let r = root("misconfigured");
    let bad = r.join("bad.toml");
    write(
        &bad,
        "id = \"x\"\n[[problem]]\nid = \"q1\"\nop = \"c2x\"\nparams = {}\nask = { system = 1 }\n",
    );
    for mode in ["gradescope", "prairielearn"] {
        let out = Command::new(env!("CARGO_BIN_EXE_pulso"))
            .args(["assignment", mode, "--assignment"])
            .arg(&bad)
            .arg("--root")
            .arg(&r)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(0), "{mode}");
        let res: Value =
            serde_json::from_str(&fs::read_to_string(r.join("results/results.json")).unwrap())
                .unwrap();
        let text = if mode == "gradescope" {
            assert_eq!(res["score"], 0.0);
            assert_eq!(res["tests"], json!([]));
            res["output"].as_str().unwrap().to_string()
        } else {
            assert_eq!(res["gradable"], false);
            res["message"].as_str().unwrap().to_string()
        };
        assert!(
            text.contains("misconfigured") && text.contains("bad.toml:4") && text.contains("c2x"),
            "{mode}: {text}"
        );
    }
}

#[test]
fn prairielearn_reads_strings_the_same_nested_or_flat() {
    // PrairieLearn's text inputs submit strings: "true", "31.0247", "" (nothing typed)
    let a = assignment();
    let p = a.problem("q4").unwrap();
    let mut vars = Map::new();
    vars.insert("K".into(), json!(8));
    let reference = pulso::assignment::validate::reference(p, &vars, &Limits::default()).unwrap();
    let gm = reference["gain_margin_db"].to_string();
    for (name, submitted) in [
        (
            "pl-strings-nested",
            json!({"q4": {"gain_margin_db": gm, "phase_margin": "", "stable": "true"}}),
        ),
        (
            "pl-strings-flat",
            json!({"q4.gain_margin_db": gm, "q4.phase_margin": "", "q4.stable": "true"}),
        ),
    ] {
        let r = pl_job(
            name,
            &json!({"params": {"q4": {"K": 8}}, "submitted_answers": submitted}),
        );
        let (code, res) = run("prairielearn", &r, &["--problem", "q4"]);
        assert_eq!(code, 0, "{name}");
        let res = res.unwrap();
        let by_name: Map<String, Value> = res["tests"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| (t["name"].as_str().unwrap().to_string(), t.clone()))
            .collect();
        assert_eq!(
            by_name["q4 /gain_margin_db"]["points"], 1.0,
            "{name}: {res}"
        );
        assert_eq!(by_name["q4 /stable"]["points"], 1.0, "{name}: {res}");
        assert_eq!(by_name["q4 /phase_margin"]["points"], 0.0, "{name}");
        assert_eq!(
            by_name["q4 /phase_margin"]["message"], "no answer",
            "{name}"
        );
        assert_eq!(res["message"], "2 of 3 points.", "{name}");
    }
}
