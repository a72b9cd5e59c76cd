//! Assignments (issue 16): the stable variant draw against an independent SHA-256, the key
//! against closed forms, right / rounded / wrong submissions with exact points, every
//! validation error with its line or pointer, CSV corners, the class timing.

use pulso::api::Limits;
use pulso::assignment::render::{self, key_json};
use pulso::assignment::{Assignment, Roster, Submission, grade_class, grade_student};
use serde_json::{Value, json};

/// The design's example, reduced to closed-form problems: q1 the ZOH of K/(s+a)
/// (G(z) = K(1-p)/a / (z-p), p = e^{-aT}), q2 the margins of K/(s(s+1)(s+5))
/// (phase crossover at sqrt(5), gain margin 30/K).
pub const TAREA: &str = r#"id = "tarea-3"
title = "Pulse transfer functions"
seed = 2026

[defaults]
tolerance = { rel = 1e-3, abs = 0.0 }

[[problem]]
id = "q1"
title = "First order with a ZOH"
statement = "Find G(z) for G(s) = {K}/(s+{a}) with a ZOH, T = {T} s."
op = "c2d"
params = { system = { expr = "{K}/(s+{a})" }, ts = "{T}", method = "zoh" }
ask = { system = 4 }
[problem.variables]
K = [1, 2, 5]
a = { min = 1, max = 3, step = 0.5 }
T = [0.5, 1]

[[problem]]
id = "q2"
op = "margins"
params = { system = { expr = "{K}/(s*(s+1)*(s+5))" } }
ask = { gain_margin_db = 1, phase_margin = 1, stable = 1 }
[problem.variables]
K = [2, 4, 8]
"#;

fn tarea() -> Assignment {
    Assignment::from_toml_str(TAREA, "tarea3.toml", &Limits::default()).unwrap()
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= 1e-12 + rel * b.abs()
}

#[test]
fn the_variant_is_the_stated_sha256_draw() {
    let a = tarea();
    // python3: int.from_bytes(hashlib.sha256(b"2026/ana.perez@uni.edu/q1").digest()[:8], "big")
    //   = 18031706031495085924; variables sorted K, T, a with 3, 2, 5 values:
    //   K = [1,2,5][h % 3], T = [0.5,1][(h/3) % 2], a = [1,..,3][(h/6) % 5]
    assert_eq!(
        Value::Object(a.variables_for("ana.perez@uni.edu", "q1").unwrap()),
        json!({"K": 2, "T": 1, "a": 1})
    );
    // h("2026/ana.perez@uni.edu/q2") = 13250082435498521762, % 3 = 2
    assert_eq!(
        Value::Object(a.variables_for("ana.perez@uni.edu", "q2").unwrap()),
        json!({"K": 8})
    );
    assert_eq!(
        Value::Object(a.variables_for("bo@uni.edu", "q1").unwrap()),
        json!({"K": 1, "T": 0.5, "a": 1})
    );
    assert_eq!(
        Value::Object(a.variables_for("bo@uni.edu", "q2").unwrap()),
        json!({"K": 2})
    );
    // the same from the JSON form of the same assignment
    let (v, _) = pulso::assignment::file::toml_to_json(TAREA, None).unwrap();
    let b = Assignment::from_json(&v, &Limits::default()).unwrap();
    assert_eq!(b, a);
    assert_eq!(a.variables_for("x", "nope"), None);
}

#[test]
fn the_key_matches_the_closed_forms() {
    let a = tarea();
    let key = render::key(&a, "ana.perez@uni.edu", None, &Limits::default()).unwrap();
    // q1: K = 2, a = 1, T = 1: p = e^-1, gain 2 (1 - e^-1)
    let sys = &key[0].fields[0].2;
    let p = (-1.0f64).exp();
    let num = sys["num"].as_array().unwrap();
    let den = sys["den"].as_array().unwrap();
    assert_eq!((num.len(), den.len()), (1, 2), "{sys}");
    let lead = den[0].as_f64().unwrap();
    assert!(
        close(num[0].as_f64().unwrap() / lead, 2.0 * (1.0 - p), 1e-12),
        "{sys}"
    );
    assert!(close(-den[1].as_f64().unwrap() / lead, p, 1e-12), "{sys}");
    // q2: K = 8: GM = 30/8, PM by bisection of |G(jw)| = 1 (python): 31.024738964520395
    let f = &key[1].fields;
    assert_eq!(f[0].0, "/gain_margin_db");
    assert!(close(
        f[0].2.as_f64().unwrap(),
        20.0 * (30.0f64 / 8.0).log10(),
        1e-9
    ));
    assert_eq!(f[1].0, "/phase_margin");
    assert!(
        close(f[1].2.as_f64().unwrap(), 31.024738964520395, 1e-6),
        "{}",
        f[1].2
    );
    assert_eq!(f[2], ("/stable".to_string(), 1.0, json!(true)));
}

#[test]
fn right_rounded_and_wrong_submissions_earn_exact_points() {
    let a = tarea();
    let limits = Limits::default();
    let key = render::key(&a, "ana.perez@uni.edu", None, &limits).unwrap();
    // the key, as a submission, earns full marks
    let right = Submission::from_json(&key_json("ana.perez@uni.edu", &key)).unwrap();
    let r = grade_student(&a, &right, None, &limits);
    assert_eq!(
        (r.score, r.max_score),
        (7.0, 7.0),
        "{}",
        serde_json::to_string(&r).unwrap()
    );
    assert!(r.unmatched.is_empty() && r.submitted);

    // rounded to 4 significant digits: within rel 1e-3
    let rounded = Submission::from_json(&json!({
        "student": "ana.perez@uni.edu",
        "answers": {"q1": {"system": "1.264/(z-0.3679)"},
                    "q2": {"gain_margin_db": 11.48, "phase_margin": 31.02, "stable": true}}
    }))
    .unwrap();
    let r = grade_student(&a, &rounded, None, &limits);
    assert_eq!(r.score, 7.0, "{}", serde_json::to_string(&r).unwrap());

    // wrong pole, wrong phase margin, no gain margin, an unknown problem, an unasked field
    let wrong = Submission::from_json(&json!({
        "student": "ana.perez@uni.edu",
        "answers": {"q1": {"system": "1.264/(z-0.5)"},
                    "q2": {"phase_margin": 45, "stable": true, "foo": 1},
                    "q9": {"x": 1}}
    }))
    .unwrap();
    let r = grade_student(&a, &wrong, None, &limits);
    assert_eq!(r.score, 1.0);
    let q1 = &r.problems[0];
    assert_eq!((q1.id.as_str(), q1.score, q1.max_score), ("q1", 0.0, 4.0));
    assert_eq!(q1.fields[0].grade.verdict, "incorrect");
    assert_eq!(q1.fields[0].max_points, 4.0);
    assert_eq!(
        Value::Object(q1.variables.clone()),
        json!({"K": 2, "T": 1, "a": 1})
    );
    let q2 = &r.problems[1];
    let verdicts: Vec<(&str, &str, f64)> = q2
        .fields
        .iter()
        .map(|f| (f.grade.field.as_str(), f.grade.message.as_str(), f.points))
        .collect();
    assert_eq!(verdicts[0], ("/gain_margin_db", "no answer", 0.0));
    assert_eq!(verdicts[1].0, "/phase_margin");
    assert!(
        verdicts[1].1.starts_with("45 instead of 31.0247"),
        "{}",
        verdicts[1].1
    );
    assert_eq!(verdicts[2], ("/stable", "correct", 1.0));
    // the reference and tolerance of the unanswered field are grade's
    assert!(close(
        q2.fields[0].grade.reference.as_f64().unwrap(),
        11.480625354554377,
        1e-6
    ));
    assert_eq!(q2.fields[0].grade.tolerance.rel, 1e-3);
    let unmatched: Vec<(&str, &str)> = r
        .unmatched
        .iter()
        .map(|u| (u.problem.as_str(), u.field.as_str()))
        .collect();
    assert_eq!(unmatched, vec![("q2", "/foo"), ("q9", "")]);

    // the object of grade --format json
    let v = serde_json::to_value(&r).unwrap();
    for k in ["student", "assignment", "score", "max_score", "problems"] {
        assert!(v.get(k).is_some(), "{k}");
    }
    for k in ["id", "score", "max_score", "fields", "variables"] {
        assert!(v["problems"][0].get(k).is_some(), "{k}");
    }
    for k in [
        "field",
        "verdict",
        "message",
        "reference",
        "tolerance",
        "points",
        "max_points",
    ] {
        assert!(v["problems"][0]["fields"][0].get(k).is_some(), "{k}");
    }
}

#[test]
fn given_variables_replace_the_draw() {
    let a = tarea();
    let limits = Limits::default();
    let over = json!({"q2": {"K": 4}});
    let s = Submission::from_json(&json!({"student": "pl-user",
        "answers": {"q2": {"gain_margin_db": 17.501225267834002}}}))
    .unwrap();
    let r = grade_student(&a, &s, over.as_object(), &limits);
    assert_eq!(
        Value::Object(r.problems[1].variables.clone()),
        json!({"K": 4})
    );
    assert_eq!(r.problems[1].fields[0].points, 1.0);
    let bad = json!({"q2": {"k": 4}});
    let r = grade_student(&a, &s, bad.as_object(), &limits);
    let e = r.problems[1].error.as_ref().unwrap();
    assert_eq!(e.field.as_deref(), Some("/variables/q2/k"));
    assert!(
        e.message.contains("no variable 'k'; its variables: K"),
        "{}",
        e.message
    );
}

/// `TAREA` with `from` replaced by `to` (exactly once).
fn edited(from: &str, to: &str) -> String {
    assert_eq!(TAREA.matches(from).count(), 1, "{from}");
    TAREA.replacen(from, to, 1)
}

fn refused(text: &str) -> (Option<usize>, String, String) {
    let e = Assignment::from_toml_str(text, "t.toml", &Limits::default()).unwrap_err();
    (
        e.line,
        e.error.field.clone().unwrap_or_default(),
        e.to_string(),
    )
}

#[test]
fn every_validation_error_names_its_line_and_pointer() {
    // unknown op
    let (line, ptr, msg) = refused(&edited("op = \"margins\"", "op = \"margin\""));
    assert_eq!((line, ptr.as_str()), (Some(22), "/problem/1/op"), "{msg}");
    assert!(msg.starts_with("t.toml:22: /problem/1/op: "), "{msg}");
    assert!(
        msg.contains("op 'margin' is not one of: c2d, feedback, margins"),
        "{msg}"
    );
    // a params member the op does not take
    let (line, ptr, msg) = refused(&edited("method = \"zoh\"", "methd = \"zoh\""));
    assert_eq!(
        (line, ptr.as_str()),
        (Some(13), "/problem/0/params/methd"),
        "{msg}"
    );
    assert!(msg.contains("unknown field `methd`"), "{msg}");
    // an asked member that is not a field of the response
    let (line, ptr, msg) = refused(&edited("stable = 1 }", "stabel = 1 }"));
    assert_eq!(
        (line, ptr.as_str()),
        (Some(24), "/problem/1/ask/stabel"),
        "{msg}"
    );
    assert!(
        msg.contains("'stabel' is not a field of the margins response; its fields: all,"),
        "{msg}"
    );
    // an object that grade grades member by member
    let (line, ptr, msg) = refused(&edited("stable = 1 }", "all = 1 }"));
    assert_eq!(
        (line, ptr.as_str()),
        (Some(24), "/problem/1/ask/all"),
        "{msg}"
    );
    assert!(
        msg.contains("/all is an object that grade grades member by member"),
        "{msg}"
    );
    // a variable used but not defined
    let (line, ptr, msg) = refused(&edited("{K}/(s*(s+1)", "{k}/(s*(s+1)"));
    assert_eq!(
        (line, ptr.as_str()),
        (Some(23), "/problem/1/params/system/expr"),
        "{msg}"
    );
    assert!(
        msg.contains("{k} is used but not defined; its variables: K"),
        "{msg}"
    );
    let (line, ptr, _) = refused(&edited("T = {T} s.", "T = {Ts} s."));
    assert_eq!((line, ptr.as_str()), (Some(11), "/problem/0/statement"));
    // a variant that does not compute: a zero sample time, not the first value
    let (line, ptr, msg) = refused(&edited("T = [0.5, 1]", "T = [0.5, 0]"));
    assert_eq!(
        (line, ptr.as_str()),
        (Some(13), "/problem/0/params/ts"),
        "{msg}"
    );
    assert!(
        msg.contains("the variant K = 1, T = 0, a = 1 does not compute"),
        "{msg}"
    );
    // bad grids and lists
    let (line, ptr, msg) = refused(&edited("max = 3, step", "max = 3.2, step"));
    assert_eq!(
        (line, ptr.as_str()),
        (Some(17), "/problem/0/variables/a/max"),
        "{msg}"
    );
    let (_, ptr, _) = refused(&edited("K = [2, 4, 8]", "K = []"));
    assert_eq!(ptr, "/problem/1/variables/K");
    let (_, ptr, _) = refused(&edited("K = [2, 4, 8]", "K = [2, true]"));
    assert_eq!(ptr, "/problem/1/variables/K/1");
    // negative points, duplicate ids, an unknown member, ids with dots
    let (line, ptr, _) = refused(&edited("system = 4", "system = -4"));
    assert_eq!((line, ptr.as_str()), (Some(14), "/problem/0/ask/system"));
    let (line, ptr, msg) = refused(&edited("id = \"q2\"", "id = \"q1\""));
    assert_eq!((line, ptr.as_str()), (Some(21), "/problem/1/id"), "{msg}");
    let (line, ptr, msg) = refused(&edited("seed = 2026", "seed = 2026\nsede = 1"));
    assert_eq!((line, ptr.as_str()), (Some(4), "/sede"), "{msg}");
    assert!(msg.contains("unknown field `sede`"), "{msg}");
    let (line, ptr, _) = refused(&edited("seed = 2026", "seed = 9223372036854775808"));
    assert_eq!((line, ptr.as_str()), (Some(3), "/seed"));
    let (_, ptr, _) = refused(&edited("id = \"q2\"", "id = \"q.2\""));
    assert_eq!(ptr, "/problem/1/id");
    // the key must grade as correct: a tolerance grade refuses
    let (line, ptr, msg) = refused(&edited("rel = 1e-3, abs", "rel = -1, abs"));
    assert_eq!(
        (line, ptr.as_str()),
        (Some(6), "/defaults/tolerance/rel"),
        "{msg}"
    );
    let (line, ptr, msg) = refused(&edited(
        "K = [2, 4, 8]",
        "K = [2, 4, 8]\n[problem.tolerance]\nfields = { phase_margin = { abs = -2 } }",
    ));
    assert_eq!(
        (line, ptr.as_str()),
        (Some(28), "/problem/1/tolerance/fields/phase_margin/abs"),
        "{msg}"
    );
    // TOML syntax
    let (line, _, msg) = refused(&edited("K = [2, 4, 8]", "K = [2, 4, 8"));
    assert_eq!(line, Some(26), "{msg}");
    // JSON: pointer only
    let e = Assignment::from_json(
        &json!({"id": "x", "problem": [{"id": "q", "op": "c2d",
        "params": {"system": "1/(s+1)", "ts": 0.1}, "ask": {"sistem": 1}}]}),
        &Limits::default(),
    )
    .unwrap_err();
    assert_eq!(e.field.as_deref(), Some("/problem/0/ask/sistem"));
    // limits
    let few = Limits {
        max_variable_values: 4,
        ..Limits::default()
    };
    let e = Assignment::from_toml_str(TAREA, "t.toml", &few).unwrap_err();
    assert_eq!(e.error.field.as_deref(), Some("/problem/0/variables/a"));
    assert!(e.to_string().contains("(max_variable_values)"), "{e}");
}

#[test]
fn a_class_csv_with_a_roster() {
    let a = tarea();
    let limits = Limits::default();
    let csv = "student,q1.system,q2.gain_margin_db,q2.phase_margin,q2.stable\n\
               ana.perez@uni.edu,1.264/(z-0.3679),11.48,31.02,true\n\
               bo@uni.edu,\"0.3935/(z-0.6065)\",23.52,,false\n\
               zed@uni.edu,,,,\n";
    let subs = Submission::class_csv(csv, Some("class.csv")).unwrap();
    let roster = Roster::from_csv(
        "student,name\nana.perez@uni.edu,Ana\nbo@uni.edu,Bo\ncy@uni.edu,Cy\n",
        None,
    )
    .unwrap();
    let class = grade_class(&a, &subs, Some(&roster), None, &limits).unwrap();
    let scores: Vec<(&str, f64, bool)> = class
        .results
        .iter()
        .map(|r| (r.student.as_str(), r.score, r.submitted))
        .collect();
    assert_eq!(
        scores,
        vec![
            ("ana.perez@uni.edu", 7.0, true),
            ("bo@uni.edu", 5.0, true),
            ("cy@uni.edu", 0.0, false),
            ("zed@uni.edu", 0.0, true),
        ]
    );
    assert_eq!(class.warnings.len(), 1);
    assert!(
        class.warnings[0].contains("'zed@uni.edu' is not in the roster"),
        "{:?}",
        class.warnings
    );
    assert_eq!(
        class.results[2].problems[0].fields[0].grade.message,
        "no submission"
    );
    assert_eq!(
        class.results[3].problems[0].fields[0].grade.message,
        "no answer"
    );
    let book = render::gradebook_csv(&a, &class.results);
    assert_eq!(
        book,
        "student,q1,q2,total\nana.perez@uni.edu,4,3,7\nbo@uni.edu,4,1,5\ncy@uni.edu,0,0,0\nzed@uni.edu,0,0,0\n"
    );
    let md = render::feedback_md(&a, &class.results[1]);
    assert!(md.contains("**Score: 5 / 7**"), "{md}");
    assert!(
        md.contains("| `/phase_margin` | 0 / 1 | incorrect | no answer |"),
        "{md}"
    );
    assert!(
        md.contains("| `/stable` | 0 / 1 | incorrect | false instead of true |"),
        "{md}"
    );
    // two submissions of one student are refused
    let twice = vec![subs[0].clone(), subs[0].clone()];
    let e = grade_class(&a, &twice, None, None, &limits).unwrap_err();
    assert!(
        e.message
            .contains("has two submissions (class.csv:2 and class.csv:2)"),
        "{}",
        e.message
    );
    // the same points as one by one
    let one = grade_student(&a, &subs[1], None, &limits);
    assert_eq!(one, class.results[1]);
}

#[test]
fn the_sheet_has_the_students_numbers() {
    let a = tarea();
    let s = render::sheet(&a, "ana.perez@uni.edu", None).unwrap();
    assert_eq!(
        s.problems[0].statement.as_deref(),
        Some("Find G(z) for G(s) = 2/(s+1) with a ZOH, T = 1 s.")
    );
    let md = render::sheet_md(&a, &s);
    assert!(
        md.contains("## q1 — First order with a ZOH (4 points)"),
        "{md}"
    );
    assert!(md.contains("- `q2.gain_margin_db` (1 point)"), "{md}");
    let html = render::sheet_html(&a, &s);
    assert!(
        html.contains("<p>Find G(z) for G(s) = 2/(s+1) with a ZOH, T = 1 s.</p>"),
        "{html}"
    );
    assert_eq!(s.max_score, 7.0);
}

/// A class of 300 students x 10 problems, graded: `cargo test --release --test it --
/// --ignored class_of_300 --nocapture` prints the time.
#[test]
#[ignore]
fn class_of_300_students_times_10_problems() {
    let mut text = String::from("id = \"big\"\nseed = 1\n");
    for i in 0..5 {
        text.push_str(&format!(
            "[[problem]]\nid = \"c{i}\"\nop = \"c2d\"\nparams = {{ system = {{ expr = \"{{K}}*exp(-{{tau}}*s)/((s+{{a}})*(s+{{b}}))\" }}, ts = \"{{T}}\", method = \"zoh\" }}\nask = {{ system = 2 }}\n[problem.variables]\nK = [1, 2, 5]\na = {{ min = 1, max = 3, step = 0.5 }}\nb = {{ min = 4, max = 6, step = 1 }}\ntau = [0.5, 1.3]\nT = [0.5, 1]\n"
        ));
        text.push_str(&format!(
            "[[problem]]\nid = \"m{i}\"\nop = \"margins\"\nparams = {{ system = {{ expr = \"{{K}}/(s*(s+1)*(s+5))\" }} }}\nask = {{ gain_margin_db = 1, phase_margin = 1, stable = 1 }}\n[problem.variables]\nK = [2, 4, 8, 10, 12]\n"
        ));
    }
    let limits = Limits::default();
    let t0 = std::time::Instant::now();
    let a = Assignment::from_toml_str(&text, "big.toml", &limits).unwrap();
    let validated = t0.elapsed();
    // each student answers with their key, one field made wrong
    let subs: Vec<Submission> = (0..300)
        .map(|i| {
            let st = format!("student{i}@uni.edu");
            let key = render::key(&a, &st, None, &limits).unwrap();
            let mut v = key_json(&st, &key);
            v["answers"]["m0"]["phase_margin"] = json!(1.0);
            Submission::from_json(&v).unwrap()
        })
        .collect();
    let t1 = std::time::Instant::now();
    let class = grade_class(&a, &subs, None, None, &limits).unwrap();
    let graded = t1.elapsed();
    assert_eq!(class.results.len(), 300);
    for r in &class.results {
        assert_eq!((r.score, r.max_score), (24.0, 25.0), "{}", r.student);
    }
    println!(
        "class of 300 x 10: validation {:.3} s, grading {:.3} s ({} grades)",
        validated.as_secs_f64(),
        graded.as_secs_f64(),
        300 * 10
    );
    assert!(graded.as_secs_f64() < 30.0);
}

fn pulso(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_pulso"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn the_cli_checks_sheets_keys_and_grades() {
    let dir = std::env::temp_dir().join(format!("pulso-assignment-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let p = |name: &str| dir.join(name).display().to_string();
    std::fs::write(p("tarea3.toml"), TAREA).unwrap();
    let (code, out, err) = pulso(&["assignment", "check", &p("tarea3.toml")]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.starts_with("tarea-3: valid, 2 problems, 7 points\n"),
        "{out}"
    );
    assert!(
        out.contains("q1 (c2d, 4 points): 30 variants of K (3), T (2), a (5), every one computed"),
        "{out}"
    );
    // a refused file: exit 2, file:line: pointer: message
    std::fs::write(p("bad.toml"), edited("op = \"margins\"", "op = \"margin\"")).unwrap();
    let (code, _, err) = pulso(&["assignment", "check", &p("bad.toml")]);
    assert_eq!(code, 2);
    assert!(
        err.contains("bad.toml:22: /problem/1/op: grade takes an analysis problem"),
        "{err}"
    );
    // the sheet (json) and the key (json: a submission) for the same student
    let (code, out, _) = pulso(&[
        "assignment",
        "sheet",
        &p("tarea3.toml"),
        "--student",
        "bo@uni.edu",
        "--format",
        "json",
    ]);
    assert_eq!(code, 0);
    let sheet: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        sheet["problems"][0]["variables"],
        json!({"K": 1, "T": 0.5, "a": 1})
    );
    assert_eq!(
        sheet["problems"][0]["statement"],
        json!("Find G(z) for G(s) = 1/(s+1) with a ZOH, T = 0.5 s.")
    );
    let (code, out, _) = pulso(&[
        "assignment",
        "key",
        &p("tarea3.toml"),
        "--student",
        "bo@uni.edu",
        "--format",
        "json",
    ]);
    assert_eq!(code, 0);
    std::fs::write(p("bo.json"), &out).unwrap();
    std::fs::write(
        p("cy.toml"),
        "student = \"cy@uni.edu\"\n[answers.q2]\ngain_margin_db = 17.5\nstable = true\n",
    )
    .unwrap();
    std::fs::write(
        p("roster.csv"),
        "student\nbo@uni.edu\ncy@uni.edu\ndee@uni.edu\n",
    )
    .unwrap();
    let (code, out, err) = pulso(&[
        "assignment",
        "grade",
        &p("tarea3.toml"),
        &p("bo.json"),
        &p("cy.toml"),
        "--roster",
        &p("roster.csv"),
        "--format",
        "csv",
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        out,
        "student,q1,q2,total\nbo@uni.edu,4,3,7\ncy@uni.edu,0,2,2\ndee@uni.edu,0,0,0\n"
    );
    let (code, out, _) = pulso(&["assignment", "grade", &p("tarea3.toml"), &p("bo.json")]);
    assert_eq!(code, 0);
    let results: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(results[0]["score"], json!(7.0));
    assert_eq!(results[0]["problems"][1]["fields"][0]["points"], json!(1.0));
    // --out: per student JSON and Markdown, the gradebook
    let (code, _, err) = pulso(&[
        "assignment",
        "grade",
        &p("tarea3.toml"),
        &p("bo.json"),
        &p("cy.toml"),
        "--out",
        &p("out"),
    ]);
    assert_eq!(code, 0, "{err}");
    for f in [
        "bo@uni.edu.json",
        "bo@uni.edu.md",
        "cy@uni.edu.json",
        "cy@uni.edu.md",
        "gradebook.csv",
    ] {
        assert!(dir.join("out").join(f).exists(), "{f}");
    }
    let md = std::fs::read_to_string(dir.join("out/cy@uni.edu.md")).unwrap();
    assert!(
        md.contains("| `/system` | 0 / 4 | incorrect | no answer |"),
        "{md}"
    );
    // an unreadable submission: every bad file named with its line, nothing graded
    std::fs::write(
        p("broken.json"),
        "{\"student\": \"x\",\n \"answers\": {\"q1\": }}",
    )
    .unwrap();
    std::fs::write(p("class.csv"), "student,q1.system\nana,1/z\nana,2/z\n").unwrap();
    let (code, out, err) = pulso(&[
        "assignment",
        "grade",
        &p("tarea3.toml"),
        &p("broken.json"),
        &p("class.csv"),
    ]);
    assert_eq!((code, out.as_str()), (2, ""));
    assert!(err.contains("broken.json:2: not valid JSON"), "{err}");
    assert!(
        err.contains("class.csv:3: student 'ana' is also on line 2"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

async fn post_json(c: &reqwest::Client, url: String, body: &Value) -> (u16, Value) {
    let r = c.post(url).json(body).send().await.unwrap();
    let status = r.status().as_u16();
    (status, r.json::<Value>().await.unwrap_or(Value::Null))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_http_routes_grade_sheet_and_key_as_the_library_does() {
    let mut args = pulso::config::ServeArgs::ephemeral();
    args.limits.max_students = 3;
    let srv = crate::http::spawn(args).await;
    let base = format!("http://{}", srv.http_addr);
    let c = crate::http::client();
    let (assignment, _) = pulso::assignment::file::toml_to_json(TAREA, None).unwrap();
    let limits = Limits::default();
    let a = tarea();

    // the key over HTTP is the library's key, and grades full marks over HTTP
    let (status, key) = post_json(
        &c,
        format!("{base}/v1/assignments/key"),
        &json!({"assignment": assignment, "student": "bo@uni.edu"}),
    )
    .await;
    assert_eq!(status, 200, "{key}");
    let lib_key = render::key(&a, "bo@uni.edu", None, &limits).unwrap();
    assert_eq!(key, key_json("bo@uni.edu", &lib_key));
    let wrong = json!({"student": "cy@uni.edu", "answers": {"q2": {"gain_margin_db": 17.5, "stable": false}}});
    let (status, graded) = post_json(
        &c,
        format!("{base}/v1/assignments/grade"),
        &json!({"assignment": assignment, "submissions": [key, wrong], "roster": ["bo@uni.edu", "cy@uni.edu", "dee@uni.edu"]}),
    )
    .await;
    assert_eq!(status, 200, "{graded}");
    let subs = vec![
        Submission::from_json(&key).unwrap(),
        Submission::from_json(&wrong).unwrap(),
    ];
    let roster = Roster {
        students: vec![
            "bo@uni.edu".into(),
            "cy@uni.edu".into(),
            "dee@uni.edu".into(),
        ],
    };
    let lib = grade_class(&a, &subs, Some(&roster), None, &limits).unwrap();
    // the same points through every path
    assert_eq!(
        graded["results"],
        serde_json::to_value(&lib.results).unwrap()
    );
    let scores: Vec<f64> = graded["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["score"].as_f64().unwrap())
        .collect();
    assert_eq!(scores, vec![7.0, 1.0, 0.0]);
    assert_eq!(graded["warnings"], json!([]));

    // the sheet
    let (status, sheet) = post_json(
        &c,
        format!("{base}/v1/assignments/sheet"),
        &json!({"assignment": assignment, "student": "bo@uni.edu", "variables": {"q2": {"K": 4}}}),
    )
    .await;
    assert_eq!(status, 200, "{sheet}");
    assert_eq!(
        sheet["problems"][0]["variables"],
        json!({"K": 1, "T": 0.5, "a": 1})
    );
    assert_eq!(sheet["problems"][1]["variables"], json!({"K": 4}));

    // problems: pointers into the body
    let mut bad = assignment.clone();
    bad["problem"][1]["op"] = json!("margin");
    for (path, body, status, field) in [
        (
            "grade",
            json!({"assignment": bad, "submissions": []}),
            400,
            "/assignment/problem/1/op",
        ),
        (
            "grade",
            json!({"assignment": assignment, "submissions": [{"student": "x", "answers": {"q1": 5}}]}),
            400,
            "/submissions/0/answers/q1",
        ),
        (
            "grade",
            json!({"assignment": assignment, "submissions": [], "variables": {"q3": {}}}),
            400,
            "/variables/q3",
        ),
        (
            "grade",
            json!({"assignment": assignment, "submissions": [], "roster": ["a", "b", "c", "d"]}),
            413,
            "/submissions",
        ),
        (
            "sheet",
            json!({"assignment": assignment, "student": "s", "variables": {"q2": {"k": 1}}}),
            400,
            "/variables/q2/k",
        ),
        (
            "key",
            json!({"assignment": assignment, "student": ""}),
            400,
            "/student",
        ),
        (
            "key",
            json!({"assignment": assignment, "student": "s", "extra": 1}),
            400,
            "/extra",
        ),
    ] {
        let (s, p) = post_json(&c, format!("{base}/v1/assignments/{path}"), &body).await;
        assert_eq!(
            (s, p["field"].as_str()),
            (status, Some(field)),
            "{path}: {p}"
        );
    }
    srv.shutdown().await;
}

/// A class above `max_sync_students`, or sent with `Prefer: respond-async`, goes through
/// the job engine: 202 + Location, one `grade_student` item per student, and each result is
/// exactly the synchronous answer's object for that student (the same points through every
/// path); the warnings, idempotency and validation are those of the synchronous route.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_big_class_is_graded_as_a_job_with_the_same_results() {
    let mut args = pulso::config::ServeArgs::ephemeral();
    args.limits.max_sync_students = 2;
    let srv = crate::http::spawn(args).await;
    let base = format!("http://{}", srv.http_addr);
    let c = crate::http::client();
    let (assignment, _) = pulso::assignment::file::toml_to_json(TAREA, None).unwrap();
    let limits = Limits::default();
    let a = tarea();
    let key = key_json(
        "bo@uni.edu",
        &render::key(&a, "bo@uni.edu", None, &limits).unwrap(),
    );
    let wrong = json!({"student": "cy@uni.edu", "answers": {"q2": {"gain_margin_db": 17.5, "stable": false}}});
    let stranger = json!({"student": "zed@uni.edu", "answers": {"q9": {"x": 1}}});
    let roster = ["bo@uni.edu", "cy@uni.edu", "dee@uni.edu"];
    let body =
        json!({"assignment": assignment, "submissions": [key, wrong, stranger], "roster": roster});

    // the synchronous reference: the library's class grading
    let subs: Vec<Submission> = [&key, &wrong, &stranger]
        .iter()
        .map(|s| Submission::from_json(s).unwrap())
        .collect();
    let lib = grade_class(
        &a,
        &subs,
        Some(&Roster {
            students: roster.iter().map(|s| s.to_string()).collect(),
        }),
        None,
        &limits,
    )
    .unwrap();

    let r = c
        .post(format!("{base}/v1/assignments/grade"))
        .header("idempotency-key", "class-1")
        .json(&body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status().as_u16(), 202);
    let loc = r.headers()["location"].to_str().unwrap().to_string();
    assert!(r.headers().get("preference-applied").is_none());
    let accepted: Value = r.json().await.unwrap();
    let id = accepted["job"]["id"].as_str().unwrap().to_string();
    assert_eq!(loc, format!("/v1/jobs/{id}"));
    assert_eq!(accepted["students"], 4);
    assert_eq!(accepted["job"]["total"], 4);
    assert_eq!(accepted["warnings"], json!(lib.warnings));
    assert_eq!(lib.warnings.len(), 1, "{:?}", lib.warnings);

    let done = crate::jobs::wait_done(&c, &base, &id, std::time::Duration::from_secs(60)).await;
    assert_eq!(done["status"], "succeeded", "{done}");
    assert_eq!(done["failed_items"], 0);
    let results = crate::jobs::all_results(&c, &base, &id, 3).await;
    let want = serde_json::to_value(&lib.results).unwrap();
    assert_eq!(results.len(), 4);
    for (i, r) in results.iter().enumerate() {
        assert_eq!(r["ok"], true, "{r}");
        assert_eq!(r["id"], want[i]["student"]);
        assert_eq!(r["result"], want[i], "student {i}");
    }
    let scores: Vec<f64> = results
        .iter()
        .map(|r| r["result"]["score"].as_f64().unwrap())
        .collect();
    assert_eq!(scores, vec![7.0, 1.0, 0.0, 0.0]);
    assert_eq!(results[2]["result"]["submitted"], false);
    assert_eq!(results[3]["result"]["unmatched"][0]["problem"], "q9");

    // the same key and body: the same job
    let again = c
        .post(format!("{base}/v1/assignments/grade"))
        .header("idempotency-key", "class-1")
        .json(&body)
        .send()
        .await
        .unwrap();
    assert_eq!(again.status().as_u16(), 202);
    let again: Value = again.json().await.unwrap();
    assert_eq!(again["job"]["id"], id.as_str());

    // a small class on request: Prefer: respond-async
    let small = json!({"assignment": assignment, "submissions": [key]});
    let r = c
        .post(format!("{base}/v1/assignments/grade"))
        .header("prefer", "wait=10, respond-async")
        .json(&small)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status().as_u16(), 202);
    assert_eq!(r.headers()["preference-applied"], "respond-async");
    let v: Value = r.json().await.unwrap();
    let small_id = v["job"]["id"].as_str().unwrap().to_string();
    crate::jobs::wait_done(&c, &base, &small_id, std::time::Duration::from_secs(60)).await;
    let one = crate::jobs::all_results(&c, &base, &small_id, 10).await;
    assert_eq!(one[0]["result"], want[0]);
    // without the preference a small class is answered at once
    let (status, sync) = post_json(&c, format!("{base}/v1/assignments/grade"), &small).await;
    assert_eq!(status, 200);
    assert_eq!(sync["results"][0], want[0]);

    // a big class is validated as the synchronous route validates it, before any job
    let mut bad = assignment.clone();
    bad["problem"][1]["op"] = json!("margin");
    let (status, problem) = post_json(
        &c,
        format!("{base}/v1/assignments/grade"),
        &json!({"assignment": bad, "submissions": [key, wrong, stranger]}),
    )
    .await;
    assert_eq!(status, 400, "{problem}");
    assert_eq!(problem["field"], "/assignment/problem/1/op");
    let dup = json!({"assignment": assignment, "submissions": [key, wrong, key]});
    let (status, problem) = post_json(&c, format!("{base}/v1/assignments/grade"), &dup).await;
    assert_eq!(status, 400, "{problem}");
    assert_eq!(problem["field"], "/submissions/2/student");
    srv.shutdown().await;
}
