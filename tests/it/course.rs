//! The example course (examples/course): its 20 submissions are generated from the key
//! (right, rounded, classic mistakes, garbage), then the sheets, keys, the graded class
//! (per-student JSON, feedback pages, gradebook) and both platforms' results are produced
//! by the `pulso` binary exactly as a teacher would run it, and everything is compared
//! with the committed files (JSON numerically, rel 1e-9; other files byte for byte).
//! `UPDATE_COURSE=1 cargo test --test it course` rewrites them.
//!
//! Besides "the same as committed", the tests check values: who gets which points, which
//! field fails with which diagnosis, that the same submission earns the same points through
//! `grade`, Gradescope and PrairieLearn, and that garbage still gets a results file that
//! says why.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use pulso::api::{Limits, Op, Request};
use pulso::assignment::{Assignment, render};
use serde_json::{Map, Value, json};

const ASSIGNMENT: &str = "assignment.toml";

/// What each generated student does.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    /// The key's answers, systems as {num, den, ts, delay} with every digit.
    Right,
    /// The same in TOML, systems as expressions with every digit.
    RightToml,
    /// Every number to 4 significant digits, systems as their 4-digit display: a rounding.
    Rounded,
    /// Every number to 2 significant digits: too coarse.
    RoundedCoarse,
    /// q1 without a z^-1 (the system times z).
    MissingZinv,
    /// q1 with a first-order hold instead of the zero-order hold.
    WrongHoldQ1,
    /// q2 with a zero-order hold instead of the first-order hold.
    WrongHoldQ2,
    /// q3's closed loop with a gain 1.25 times too large.
    GainQ3,
    /// q4: the phase margin in radians, the gain margin as a ratio instead of dB.
    UnitsQ4,
    /// q5: the overshoot as a fraction instead of a percentage.
    FractionQ5,
    /// q6: Kv without the sample time (Kv/T), and the ramp error from it.
    KvQ6,
    /// q3: the loop called unstable.
    StableQ3,
    /// Only q1..q3 answered.
    OnlyFirstThree,
    /// q1's expression does not parse.
    InvalidExpr,
    /// Right, plus an answer to an unknown problem and an unasked field.
    Extra,
    /// Right, systems as zeros/poles/gain, in TOML.
    Zpk,
    /// q1 without a z^-1 and q2 with a zero-order hold.
    TwoMistakes,
    /// q2 without the plant's gain K.
    GainQ2,
    /// A file that is not JSON.
    GarbageText,
    /// JSON, but `answers` is a list.
    GarbageSchema,
}

const STUDENTS: [(&str, Kind); 20] = [
    ("s01.garcia@uni.example", Kind::Right),
    ("s02.martinez@uni.example", Kind::RightToml),
    ("s03.rodriguez@uni.example", Kind::Rounded),
    ("s04.hernandez@uni.example", Kind::RoundedCoarse),
    ("s05.lopez@uni.example", Kind::MissingZinv),
    ("s06.gonzalez@uni.example", Kind::WrongHoldQ1),
    ("s07.perez@uni.example", Kind::WrongHoldQ2),
    ("s08.sanchez@uni.example", Kind::GainQ3),
    ("s09.ramirez@uni.example", Kind::UnitsQ4),
    ("s10.torres@uni.example", Kind::FractionQ5),
    ("s11.flores@uni.example", Kind::KvQ6),
    ("s12.rivera@uni.example", Kind::StableQ3),
    ("s13.gomez@uni.example", Kind::OnlyFirstThree),
    ("s14.morales@uni.example", Kind::InvalidExpr),
    ("s15.reyes@uni.example", Kind::Extra),
    ("s16.cruz@uni.example", Kind::Zpk),
    ("s17.ortiz@uni.example", Kind::TwoMistakes),
    ("s18.gutierrez@uni.example", Kind::GainQ2),
    ("s19.diaz@uni.example", Kind::GarbageText),
    ("s20.castillo@uni.example", Kind::GarbageSchema),
];

fn course_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/course")
}

fn limits() -> Limits {
    Limits::default()
}

fn assignment() -> Assignment {
    Assignment::from_path(&course_dir().join(ASSIGNMENT), &limits()).unwrap()
}

/// `x` to `n` significant digits.
fn sig(x: f64, n: usize) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    format!("{x:.*e}", n - 1).parse().unwrap()
}

/// Every number of `v` to `n` significant digits (systems through their num/den only).
fn round_all(v: &Value, n: usize) -> Value {
    match v {
        Value::Number(x) if x.is_f64() => json!(sig(x.as_f64().unwrap(), n)),
        Value::Array(a) => Value::Array(a.iter().map(|x| round_all(x, n)).collect()),
        Value::Object(o) => Value::Object(
            o.iter()
                .map(|(k, x)| (k.clone(), round_all(x, n)))
                .collect(),
        ),
        other => other.clone(),
    }
}

fn is_system(v: &Value) -> bool {
    v.get("num").is_some() && v.get("den").is_some()
}

/// A system as a student writes it: {num, den, ts, delay}.
fn tf(v: &Value) -> Value {
    let mut o = Map::new();
    for k in ["num", "den", "ts", "delay"] {
        if let Some(x) = v.get(k)
            && !(k == "delay" && x == &json!(0))
        {
            o.insert(k.into(), x.clone());
        }
    }
    Value::Object(o)
}

/// A system as zeros, poles and gain.
fn zpk(v: &Value) -> Value {
    let mut o = Map::new();
    for k in ["zeros", "poles", "gain", "ts", "delay"] {
        if let Some(x) = v.get(k)
            && !(k == "delay" && x == &json!(0))
        {
            o.insert(k.into(), x.clone());
        }
    }
    Value::Object(o)
}

/// A polynomial in `var` with every digit: `0.5*z^2 - 1.25*z + 3`.
fn poly(c: &[Value], var: &str) -> String {
    let n = c.len();
    let mut s = String::new();
    for (i, x) in c.iter().enumerate() {
        let x = x.as_f64().unwrap();
        if x == 0.0 {
            continue;
        }
        let p = n - 1 - i;
        let mag = format!("{}", x.abs());
        let term = match p {
            0 => mag,
            1 => format!("{mag}*{var}"),
            _ => format!("{mag}*{var}^{p}"),
        };
        if s.is_empty() {
            s = if x < 0.0 { format!("-{term}") } else { term };
        } else {
            s.push_str(if x < 0.0 { " - " } else { " + " });
            s.push_str(&term);
        }
    }
    if s.is_empty() { "0".into() } else { s }
}

/// A discrete system as an expression in z with every digit.
fn expr(v: &Value) -> String {
    let num = poly(v["num"].as_array().unwrap(), "z");
    let den = poly(v["den"].as_array().unwrap(), "z");
    let d = v.get("delay").and_then(Value::as_u64).unwrap_or(0);
    let body = format!("({num})/({den})");
    if d > 0 {
        format!("z^(-{d})*{body}")
    } else {
        body
    }
}

/// Every system of an answer through `f`.
fn systems(v: &Value, f: &dyn Fn(&Value) -> Value) -> Value {
    match v {
        v if is_system(v) => f(v),
        Value::Object(o) => {
            Value::Object(o.iter().map(|(k, x)| (k.clone(), systems(x, f))).collect())
        }
        other => other.clone(),
    }
}

/// The system times z: one z^-1 fewer.
fn times_z(v: &Value) -> Value {
    let mut s = tf(v);
    let d = s.get("delay").and_then(Value::as_u64).unwrap_or(0);
    let den = s["den"].as_array().unwrap().clone();
    if d > 0 {
        s["delay"] = json!(d - 1);
    } else if den.last() == Some(&json!(0.0)) {
        s["den"] = Value::Array(den[..den.len() - 1].to_vec());
    } else {
        s["num"].as_array_mut().unwrap().push(json!(0.0));
    }
    s
}

fn scale_num(v: &Value, k: f64) -> Value {
    let mut s = tf(v);
    let num: Vec<Value> = s["num"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| json!(x.as_f64().unwrap() * k))
        .collect();
    s["num"] = Value::Array(num);
    s
}

/// q1 or q2 of `student` discretised with another hold.
fn with_hold(a: &Assignment, student: &str, problem: &str, method: &str) -> Value {
    let p = a.problem(problem).unwrap();
    let vars = a.variables_for(student, problem).unwrap();
    let mut params = p.params_for(&vars).unwrap();
    params["method"] = json!(method);
    let req = Request::from_value(Op::C2d, params).unwrap();
    let r = serde_json::to_value(pulso::api::execute(&req, &limits()).unwrap()).unwrap();
    tf(&r["system"])
}

/// The submission file (name, text) of one generated student.
fn submission(a: &Assignment, student: &str, kind: Kind) -> (String, String) {
    let key = render::key(a, student, None, &limits()).unwrap();
    let full = render::key_json(student, &key);
    let mut ans = full["answers"].clone();
    let plain = |ans: &Value| systems(ans, &tf);
    let stem = pulso::assignment::cli::file_stem(student);
    let json_file = |ans: Value| {
        let text = serde_json::to_string_pretty(&json!({"student": student, "answers": ans}))
            .unwrap()
            + "\n";
        (format!("{stem}.json"), text)
    };
    match kind {
        Kind::Right => json_file(plain(&ans)),
        Kind::RightToml | Kind::Zpk => {
            let ans = if kind == Kind::Zpk {
                systems(&ans, &zpk)
            } else {
                systems(&ans, &|v| Value::String(expr(v)))
            };
            let doc = json!({"student": student, "answers": ans});
            let text = toml_text(&doc);
            (format!("{stem}.toml"), text)
        }
        Kind::Rounded => {
            let ans = systems(&round_all(&ans, 4), &|v| v["display"].clone());
            json_file(ans)
        }
        Kind::RoundedCoarse => json_file(round_all(&plain(&ans), 2)),
        Kind::MissingZinv => {
            ans["q1"]["system"] = times_z(&ans["q1"]["system"]);
            json_file(plain(&ans))
        }
        Kind::WrongHoldQ1 => {
            ans["q1"]["system"] = with_hold(a, student, "q1", "foh");
            json_file(plain(&ans))
        }
        Kind::WrongHoldQ2 => {
            ans["q2"]["system"] = with_hold(a, student, "q2", "zoh");
            json_file(plain(&ans))
        }
        Kind::GainQ3 => {
            ans["q3"]["system"] = scale_num(&ans["q3"]["system"], 1.25);
            json_file(plain(&ans))
        }
        Kind::UnitsQ4 => {
            let pm = ans["q4"]["phase_margin"].as_f64().unwrap();
            let gm = ans["q4"]["gain_margin_db"].as_f64().unwrap();
            ans["q4"]["phase_margin"] = json!(pm.to_radians());
            ans["q4"]["gain_margin_db"] = json!(10f64.powf(gm / 20.0));
            json_file(plain(&ans))
        }
        Kind::FractionQ5 => {
            let os = ans["q5"]["info"]["overshoot"].as_f64().unwrap();
            ans["q5"]["info"]["overshoot"] = json!(os / 100.0);
            json_file(plain(&ans))
        }
        Kind::KvQ6 => {
            let t = a.variables_for(student, "q6").unwrap()["T"]
                .as_f64()
                .unwrap();
            let kv = ans["q6"]["kv"].as_f64().unwrap() / t;
            ans["q6"]["kv"] = json!(kv);
            ans["q6"]["errors"]["ramp"] = json!(1.0 / kv);
            json_file(plain(&ans))
        }
        Kind::StableQ3 => {
            ans["q3"]["stable"] = json!(!ans["q3"]["stable"].as_bool().unwrap());
            json_file(plain(&ans))
        }
        Kind::OnlyFirstThree => {
            let o = ans.as_object_mut().unwrap();
            o.retain(|k, _| ["q1", "q2", "q3"].contains(&k.as_str()));
            json_file(plain(&ans))
        }
        Kind::InvalidExpr => {
            ans["q1"]["system"] = json!("0.1389*(z^2 + 3.72*z + 0.2088/(z^3 - 0.1851*z^2");
            json_file(plain(&ans))
        }
        Kind::Extra => {
            ans["q4"]["delay_margin"] = json!(1.29);
            ans["q7"] = json!({"system": "1/(z-0.5)"});
            json_file(plain(&ans))
        }
        Kind::TwoMistakes => {
            ans["q1"]["system"] = times_z(&ans["q1"]["system"]);
            ans["q2"]["system"] = with_hold(a, student, "q2", "zoh");
            json_file(plain(&ans))
        }
        Kind::GainQ2 => {
            let k = a.variables_for(student, "q2").unwrap()["K"]
                .as_f64()
                .unwrap();
            ans["q2"]["system"] = scale_num(&ans["q2"]["system"], 1.0 / k);
            json_file(plain(&ans))
        }
        Kind::GarbageText => (
            format!("{stem}.json"),
            "q1: (0.1389 z^2 + 0.5167 z) / (z^3 - 0.1851 z^2)\nq2: I did not finish this one\n"
                .into(),
        ),
        Kind::GarbageSchema => (
            format!("{stem}.json"),
            serde_json::to_string_pretty(
                &json!({"student": student, "answers": [ans["q1"].clone()]}),
            )
            .unwrap()
                + "\n",
        ),
    }
}

/// A TOML value written inline (strings as JSON strings, which TOML reads the same).
fn toml_inline(v: &Value) -> String {
    match v {
        Value::Object(o) => {
            let items: Vec<String> = o
                .iter()
                .map(|(k, x)| format!("{k} = {}", toml_inline(x)))
                .collect();
            format!("{{ {} }}", items.join(", "))
        }
        Value::Array(a) => format!(
            "[{}]",
            a.iter().map(toml_inline).collect::<Vec<_>>().join(", ")
        ),
        other => other.to_string(),
    }
}

/// A JSON object as a TOML document: plain members first, then one table per object
/// member (zeros/poles/systems kept inline where they are arrays).
fn toml_text(doc: &Value) -> String {
    fn table(path: &str, o: &Map<String, Value>, out: &mut String) {
        if !path.is_empty() {
            out.push_str(&format!("\n[{path}]\n"));
        }
        for (k, v) in o {
            if !v.is_object() {
                out.push_str(&format!("{k} = {}\n", toml_inline(v)));
            }
        }
        for (k, v) in o {
            if let Value::Object(inner) = v {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                table(&p, inner, out);
            }
        }
    }
    let mut out = String::new();
    table("", doc.as_object().unwrap(), &mut out);
    out
}

fn pulso(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_pulso"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn pulso_ok(args: &[&str]) -> String {
    let (code, out, err) = pulso(args);
    assert_eq!(code, 0, "pulso {args:?}: {err}");
    out
}

fn write(path: &Path, text: &str) {
    fs::create_dir_all(path.parent().unwrap()).unwrap();
    fs::write(path, text).unwrap();
}

fn copy_dir(from: &Path, to: &Path) {
    fs::create_dir_all(to).unwrap();
    for e in fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let t = to.join(e.file_name());
        if e.path().is_dir() {
            copy_dir(&e.path(), &t);
        } else {
            fs::copy(e.path(), t).unwrap();
        }
    }
}

/// A Gradescope autograder root for one submission file.
fn gradescope_root(root: &Path, student: &str, sub: &Path) {
    let ext = sub.extension().unwrap().to_str().unwrap();
    fs::create_dir_all(root.join("submission")).unwrap();
    fs::copy(sub, root.join(format!("submission/answers.{ext}"))).unwrap();
    let meta = json!({
        "id": 123456, "created_at": "2026-12-18T10:00:00.000000-08:00",
        "assignment": {"id": 25828, "course_id": 1234, "title": "Homework 3", "total_points": "21.0"},
        "submission_method": "upload",
        "users": [{"email": student, "id": 1, "name": student.split('@').next().unwrap()}],
        "previous_submissions": []
    });
    write(&root.join("submission_metadata.json"), &meta.to_string());
}

/// A PrairieLearn job root: the submission's answers as `submitted_answers` (nested for
/// even-numbered students, flat `q1.system` names for odd ones), the student's variables
/// as `params` (per problem id); a garbage file goes to student/ with nothing submitted.
fn prairielearn_root(root: &Path, a: &Assignment, i: usize, student: &str, sub: &Path) {
    let params: Map<String, Value> = a
        .problems
        .iter()
        .map(|p| {
            (
                p.id.clone(),
                Value::Object(a.variables_for(student, &p.id).unwrap()),
            )
        })
        .collect();
    let parsed = pulso::assignment::Submission::from_path(sub).ok();
    let submitted = match parsed {
        None => {
            fs::create_dir_all(root.join("student")).unwrap();
            fs::copy(sub, root.join("student/answers.json")).unwrap();
            Map::new()
        }
        Some(s) if i % 2 == 1 => s.answers.into_iter().collect(),
        Some(s) => {
            let mut flat = Map::new();
            for (pid, ans) in s.answers {
                flatten(&pid, &ans, &mut flat);
            }
            flat
        }
    };
    let data = json!({
        "params": params, "correct_answers": {}, "submitted_answers": submitted,
        "format_errors": {}, "partial_scores": {}, "score": 0, "feedback": {},
        "variant_seed": 1000 + i, "options": {}, "raw_submitted_answers": {}
    });
    write(&root.join("data/data.json"), &data.to_string());
}

/// Flat answer names as a class CSV's columns; systems as their JSON text.
fn flatten(prefix: &str, v: &Value, out: &mut Map<String, Value>) {
    match v {
        Value::Object(o)
            if !is_system(v) && !o.contains_key("zeros") && !o.contains_key("expr") =>
        {
            for (k, x) in o {
                flatten(&format!("{prefix}.{k}"), x, out);
            }
        }
        Value::Object(_) => {
            out.insert(prefix.into(), Value::String(v.to_string()));
        }
        other => {
            out.insert(prefix.into(), other.clone());
        }
    }
}

/// Everything the course produces, into `out`.
fn produce(out: &Path) {
    let a = assignment();
    let src = course_dir().join(ASSIGNMENT);
    let src_s = src.to_str().unwrap();
    let mut roster = String::from("student,name\n");
    let mut subs = Vec::new();
    for (student, kind) in STUDENTS {
        let (name, text) = submission(&a, student, kind);
        let p = out.join("submissions").join(&name);
        write(&p, &text);
        roster.push_str(&format!(
            "{student},{}\n",
            student.split('@').next().unwrap()
        ));
        subs.push(p);
    }
    write(&out.join("roster.csv"), &roster);

    let work = out.join(".work");
    for d in ["gradescope", "prairielearn"] {
        fs::create_dir_all(out.join(d)).unwrap();
    }
    std::thread::scope(|s| {
        let chunks: Vec<Vec<(usize, &(&str, Kind))>> = {
            let all: Vec<(usize, &(&str, Kind))> = STUDENTS.iter().enumerate().collect();
            vec![
                all.iter().step_by(2).cloned().collect(),
                all.iter().skip(1).step_by(2).cloned().collect(),
            ]
        };
        for chunk in chunks {
            let (out, work, subs, a) = (&out, &work, &subs, &a);
            s.spawn(move || {
                for (i, (student, _)) in chunk {
                    let stem = pulso::assignment::cli::file_stem(student);
                    let sheet = pulso_ok(&["assignment", "sheet", src_s, "--student", student]);
                    write(&out.join(format!("sheets/{stem}.md")), &sheet);
                    let key = pulso_ok(&["assignment", "key", src_s, "--student", student]);
                    write(&out.join(format!("key/{stem}.md")), &key);
                    let gs = work.join(format!("gs-{i}"));
                    gradescope_root(&gs, student, &subs[i]);
                    pulso_ok(&[
                        "assignment",
                        "gradescope",
                        "--assignment",
                        src_s,
                        "--root",
                        gs.to_str().unwrap(),
                    ]);
                    fs::copy(
                        gs.join("results/results.json"),
                        out.join(format!("gradescope/{stem}.json")),
                    )
                    .unwrap();
                    let pl = work.join(format!("pl-{i}"));
                    prairielearn_root(&pl, a, i, student, &subs[i]);
                    pulso_ok(&[
                        "assignment",
                        "prairielearn",
                        "--assignment",
                        src_s,
                        "--root",
                        pl.to_str().unwrap(),
                    ]);
                    fs::copy(
                        pl.join("results/results.json"),
                        out.join(format!("prairielearn/{stem}.json")),
                    )
                    .unwrap();
                }
            });
        }
    });
    let html = pulso_ok(&[
        "assignment",
        "sheet",
        src_s,
        "--student",
        STUDENTS[0].0,
        "--format",
        "html",
    ]);
    write(
        &out.join(format!(
            "sheets/{}.html",
            pulso::assignment::cli::file_stem(STUDENTS[0].0)
        )),
        &html,
    );

    // the class: every readable submission, the roster for the two unreadable ones
    let readable: Vec<String> = subs
        .iter()
        .filter(|p| pulso::assignment::Submission::from_path(p).is_ok())
        .map(|p| p.to_str().unwrap().to_string())
        .collect();
    let roster_p = out.join("roster.csv");
    let graded = out.join("graded");
    let mut args = vec!["assignment", "grade", src_s];
    args.extend(readable.iter().map(String::as_str));
    args.extend([
        "--roster",
        roster_p.to_str().unwrap(),
        "--out",
        graded.to_str().unwrap(),
    ]);
    pulso_ok(&args);
    fs::remove_dir_all(&work).unwrap();
}

/// Every file under `dir`, relative.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    fn walk(base: &Path, d: &Path, out: &mut Vec<PathBuf>) {
        for e in fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(base, &p, out);
            } else {
                out.push(p.strip_prefix(base).unwrap().to_path_buf());
            }
        }
    }
    if dir.exists() {
        walk(dir, dir, &mut out);
    }
    out.sort();
    out
}

fn close(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            (x - y).abs() <= 1e-9 * x.abs().max(y.abs()) + 1e-300
        }
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| close(p, q))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| close(v, w)))
        }
        _ => a == b,
    }
}

/// The produced course, once per test run (the tests below read it).
fn produced() -> &'static Path {
    static DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(|| {
        let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("course");
        let _ = fs::remove_dir_all(&d);
        produce(&d);
        d
    })
}

/// The directories of examples/course that the test produces (the rest is hand-written).
const PRODUCED: [&str; 7] = [
    "submissions",
    "sheets",
    "key",
    "graded",
    "gradescope",
    "prairielearn",
    "roster.csv",
];

#[test]
fn the_committed_course_is_what_pulso_produces() {
    let new = produced();
    let old = course_dir();
    if std::env::var_os("UPDATE_COURSE").is_some() {
        for d in PRODUCED {
            let p = old.join(d);
            if p.is_dir() {
                fs::remove_dir_all(&p).unwrap();
            } else if p.exists() {
                fs::remove_file(&p).unwrap();
            }
            let q = new.join(d);
            if q.is_dir() {
                copy_dir(&q, &p);
            } else {
                fs::copy(&q, &p).unwrap();
            }
        }
    }
    let committed: Vec<PathBuf> = files(&old)
        .into_iter()
        .filter(|p| PRODUCED.iter().any(|d| p.starts_with(d)))
        .collect();
    let fresh = files(new);
    assert_eq!(
        committed, fresh,
        "the files of examples/course differ (UPDATE_COURSE=1 rewrites them)"
    );
    let mut differ = Vec::new();
    for f in &fresh {
        let (a, b) = (
            fs::read_to_string(old.join(f)).unwrap(),
            fs::read_to_string(new.join(f)).unwrap(),
        );
        let same = if f.extension().is_some_and(|e| e == "json") {
            match (
                serde_json::from_str::<Value>(&a),
                serde_json::from_str::<Value>(&b),
            ) {
                (Ok(x), Ok(y)) => close(&x, &y),
                _ => a == b,
            }
        } else {
            a == b
        };
        if !same {
            differ.push(f.display().to_string());
        }
    }
    assert!(
        differ.is_empty(),
        "differ from what pulso produces (UPDATE_COURSE=1 rewrites them): {differ:?}"
    );
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&fs::read_to_string(p).unwrap()).unwrap()
}

/// Per student: (grade's points per "q1 /system", grade's score).
fn graded(stem: &str) -> (BTreeMap<String, f64>, f64) {
    let r = read_json(&produced().join(format!("graded/{stem}.json")));
    let mut pts = BTreeMap::new();
    for p in r["problems"].as_array().unwrap() {
        for f in p["fields"].as_array().unwrap() {
            pts.insert(
                format!(
                    "{} {}",
                    p["id"].as_str().unwrap(),
                    f["field"].as_str().unwrap()
                ),
                f["points"].as_f64().unwrap(),
            );
        }
    }
    (pts, r["score"].as_f64().unwrap())
}

#[test]
fn each_student_gets_the_points_of_their_mistakes_with_the_diagnosis() {
    let dir = produced();
    let max = assignment().max_score();
    assert_eq!(max, 21.0);
    // student -> (the tests that fail, a word each failing feedback contains)
    let want: BTreeMap<&str, Vec<(&str, &str)>> = BTreeMap::from([
        ("s01.garcia@uni.example", vec![]),
        ("s02.martinez@uni.example", vec![]),
        ("s03.rodriguez@uni.example", vec![]),
        (
            "s05.lopez@uni.example",
            vec![("q1 /system", "a z^-1 factor is missing")],
        ),
        (
            "s06.gonzalez@uni.example",
            vec![("q1 /system", "zeros differ")],
        ),
        (
            "s07.perez@uni.example",
            vec![("q2 /system", "zero -0.87531 is missing")],
        ),
        (
            "s08.sanchez@uni.example",
            vec![("q3 /system", "is 1.25 times the reference")],
        ),
        (
            "s09.ramirez@uni.example",
            vec![
                ("q4 /gain_margin_db", "3.75 instead of 11.4806"),
                ("q4 /phase_margin", "instead of 31.0247"),
            ],
        ),
        (
            "s10.torres@uni.example",
            vec![("q5 /info/overshoot", "0.444344 instead of 44.4344")],
        ),
        (
            "s11.flores@uni.example",
            vec![
                ("q6 /errors/ramp", "0.1 instead of 1"),
                ("q6 /kv", "10 instead of 1"),
            ],
        ),
        (
            "s12.rivera@uni.example",
            vec![("q3 /stable", "false instead of true")],
        ),
        (
            "s13.gomez@uni.example",
            vec![
                ("q4 /gain_margin_db", "no answer"),
                ("q4 /phase_margin", "no answer"),
                ("q4 /stable", "no answer"),
                ("q5 /info/overshoot", "no answer"),
                ("q5 /info/peak_time", "no answer"),
                ("q5 /info/settling_time", "no answer"),
                ("q6 /errors/ramp", "no answer"),
                ("q6 /kv", "no answer"),
            ],
        ),
        (
            "s14.morales@uni.example",
            vec![("q1 /system", "cannot be read")],
        ),
        ("s15.reyes@uni.example", vec![]),
        ("s16.cruz@uni.example", vec![]),
        (
            "s17.ortiz@uni.example",
            vec![
                ("q1 /system", "a z^-1 factor is missing"),
                ("q2 /system", ""),
            ],
        ),
        (
            "s18.gutierrez@uni.example",
            vec![("q2 /system", "is 0.33333 times the reference")],
        ),
    ]);
    let points: BTreeMap<String, f64> = assignment()
        .problems
        .iter()
        .flat_map(|p| {
            p.ask
                .iter()
                .map(move |x| (format!("{} {}", p.id, x.pointer), x.points))
        })
        .collect();
    for (student, fails) in &want {
        let stem = pulso::assignment::cli::file_stem(student);
        let gs = read_json(&dir.join(format!("gradescope/{stem}.json")));
        let lost: f64 = fails.iter().map(|(t, _)| points[*t]).sum();
        assert_eq!(
            gs["score"].as_f64().unwrap(),
            max - lost,
            "{student}: {}",
            gs["output"]
        );
        for t in gs["tests"].as_array().unwrap() {
            let name = t["name"].as_str().unwrap();
            match fails.iter().find(|(n, _)| *n == name) {
                Some((_, word)) => {
                    assert_eq!(t["status"], "failed", "{student} {name}");
                    assert_eq!(t["score"], 0.0, "{student} {name}");
                    assert!(
                        t["output"].as_str().unwrap().contains(word),
                        "{student} {name}: {}",
                        t["output"]
                    );
                }
                None => {
                    assert_eq!(t["status"], "passed", "{student} {name}: {}", t["output"]);
                    assert_eq!(
                        t["score"].as_f64().unwrap(),
                        points[name],
                        "{student} {name}"
                    );
                }
            }
        }
        // the same points through grade, Gradescope and PrairieLearn
        let (by_field, score) = graded(&stem);
        let gs_fields: BTreeMap<String, f64> = gs["tests"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| {
                (
                    t["name"].as_str().unwrap().to_string(),
                    t["score"].as_f64().unwrap(),
                )
            })
            .collect();
        assert_eq!(
            by_field, gs_fields,
            "{student}: grade and Gradescope differ"
        );
        assert_eq!(score, max - lost, "{student}: grade's score");
        let pl = read_json(&dir.join(format!("prairielearn/{stem}.json")));
        assert_eq!(pl["gradable"], true, "{student}");
        assert!(
            (pl["score"].as_f64().unwrap() - (max - lost) / max).abs() < 1e-12,
            "{student}: {}",
            pl["score"]
        );
        let pl_fields: BTreeMap<String, f64> = pl["tests"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| {
                (
                    t["name"].as_str().unwrap().to_string(),
                    t["points"].as_f64().unwrap(),
                )
            })
            .collect();
        assert_eq!(
            by_field, pl_fields,
            "{student}: grade and PrairieLearn differ"
        );
    }
    // too coarse a rounding loses points somewhere, never everything
    let (_, coarse) = graded("s04.hernandez@uni.example");
    assert!(coarse < max && coarse > 0.0, "{coarse}");
    // answers that are not graded are reported, not dropped
    let extra = read_json(&dir.join("gradescope/s15.reyes@uni.example.json"));
    let out = extra["output"].as_str().unwrap();
    assert!(
        out.contains("q7 was not graded") && out.contains("q4 /delay_margin was not graded"),
        "{out}"
    );
}

#[test]
fn unreadable_submissions_still_get_results_that_say_why() {
    let dir = produced();
    for (stem, why) in [
        ("s19.diaz@uni.example", "not valid JSON"),
        ("s20.castillo@uni.example", "/answers"),
    ] {
        let gs = read_json(&dir.join(format!("gradescope/{stem}.json")));
        assert_eq!(gs["score"], 0.0, "{stem}");
        let out = gs["output"].as_str().unwrap();
        assert!(
            out.contains("could not be graded") && out.contains(why),
            "{stem}: {out}"
        );
        let tests = gs["tests"].as_array().unwrap();
        assert_eq!(tests.len(), 12);
        assert!(
            tests
                .iter()
                .all(|t| t["score"] == 0.0 && t["status"] == "failed")
        );
        assert_eq!(
            tests
                .iter()
                .map(|t| t["max_score"].as_f64().unwrap())
                .sum::<f64>(),
            21.0
        );
        let pl = read_json(&dir.join(format!("prairielearn/{stem}.json")));
        assert_eq!(pl["gradable"], false, "{stem}");
        let m = pl["message"].as_str().unwrap();
        assert!(
            m.contains("could not be graded") && m.contains(why),
            "{stem}: {m}"
        );
        assert_eq!(pl["format_errors"], json!([m]));
        assert!(pl.get("score").is_none() && pl.get("tests").is_none());
        // the gradebook lists them from the roster, with 0
        let r = read_json(&dir.join(format!("graded/{stem}.json")));
        assert_eq!(r["submitted"], false);
        assert_eq!(r["score"], 0.0);
    }
    let gradebook = fs::read_to_string(dir.join("graded/gradebook.csv")).unwrap();
    assert_eq!(gradebook.lines().count(), 21, "{gradebook}");
}

#[test]
fn a_students_numbers_are_the_same_on_the_sheet_the_key_and_the_platforms() {
    let dir = produced();
    let a = assignment();
    for (student, _) in STUDENTS.iter().take(5) {
        let stem = pulso::assignment::cli::file_stem(student);
        let sheet = fs::read_to_string(dir.join(format!("sheets/{stem}.md"))).unwrap();
        let key = fs::read_to_string(dir.join(format!("key/{stem}.md"))).unwrap();
        let vars = a.variables_for(student, "q4").unwrap();
        let k = vars["K"].to_string();
        let statement = format!("L(s) = {k} / (s (s + 1) (s + 5))");
        assert!(
            sheet.contains(&statement),
            "{student}: {statement} not on the sheet"
        );
        assert!(
            key.contains(&format!("K = {k}")),
            "{student}: K = {k} not in the key"
        );
        let r = read_json(&dir.join(format!("graded/{stem}.json")));
        assert_eq!(r["problems"][3]["variables"]["K"], vars["K"], "{student}");
    }
    // different students get different numbers somewhere
    let v: Vec<Value> = STUDENTS
        .iter()
        .map(|(s, _)| {
            json!(
                a.problems
                    .iter()
                    .map(|p| a.variables_for(s, &p.id))
                    .collect::<Vec<_>>()
            )
        })
        .collect();
    let distinct: std::collections::BTreeSet<String> = v.iter().map(Value::to_string).collect();
    assert!(
        distinct.len() >= 18,
        "{} distinct variants of 20",
        distinct.len()
    );
}

/// The example course over HTTP, at once and as a job (`Prefer: respond-async`): every
/// student's result is the committed `graded/<student>.json` that `pulso assignment grade`
/// wrote — the same submission gets the same points through the CLI, the synchronous route
/// and the job engine.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_course_grades_the_same_over_http_at_once_and_as_a_job() {
    let dir = course_dir();
    let (assignment, _) = pulso::assignment::file::read_path(&dir.join(ASSIGNMENT)).unwrap();
    let mut paths: Vec<PathBuf> = fs::read_dir(dir.join("submissions"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    paths.sort();
    let submissions: Vec<Value> = paths
        .iter()
        .filter_map(|p| pulso::assignment::Submission::from_path(p).ok())
        .map(|s| json!({"student": s.student, "answers": s.answers}))
        .collect();
    assert_eq!(
        submissions.len(),
        18,
        "the two garbage files are unreadable"
    );
    let roster: Vec<String> = STUDENTS.iter().map(|(s, _)| s.to_string()).collect();
    let body = json!({"assignment": assignment, "submissions": submissions, "roster": roster});
    let committed: Vec<Value> = roster
        .iter()
        .map(|s| {
            read_json(&dir.join(format!(
                "graded/{}.json",
                pulso::assignment::cli::file_stem(s)
            )))
        })
        .collect();

    let srv = crate::http::spawn(pulso::config::ServeArgs::ephemeral()).await;
    let base = format!("http://{}", srv.http_addr);
    let c = crate::http::client();
    let url = format!("{base}/v1/assignments/grade");
    let r = c.post(&url).json(&body).send().await.unwrap();
    assert_eq!(r.status().as_u16(), 200);
    let at_once: Value = r.json().await.unwrap();
    let at_once = at_once["results"].as_array().unwrap().clone();
    assert_eq!(at_once.len(), 20);
    for (got, want) in at_once.iter().zip(&committed) {
        assert!(close(got, want), "{} differs from graded/", want["student"]);
    }

    let r = c
        .post(&url)
        .header("prefer", "respond-async")
        .json(&body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status().as_u16(), 202);
    let accepted: Value = r.json().await.unwrap();
    let id = accepted["job"]["id"].as_str().unwrap().to_string();
    let done = crate::jobs::wait_done(&c, &base, &id, std::time::Duration::from_secs(120)).await;
    assert_eq!(done["status"], "succeeded", "{done}");
    let results = crate::jobs::all_results(&c, &base, &id, 7).await;
    assert_eq!(results.len(), 20);
    for (i, r) in results.iter().enumerate() {
        assert_eq!(r["id"], committed[i]["student"]);
        assert_eq!(
            r["result"], at_once[i],
            "{}: the job and the route differ",
            r["id"]
        );
    }
    srv.shutdown().await;
}
