//! PrairieLearn's external grader (docs/PLATFORMS.md, "PrairieLearn").
//!
//! Layout (PrairieLearn mounts it at ROOT, `/grade`):
//!
//! * `ROOT/data/data.json`: the question's `data` object. `submitted_answers` holds the
//!   answers, either nested per problem (`{"q1": {"system": "..."}}`) or with flat answer
//!   names as CSV columns are written (`"q1.system"`, `"q4.info.overshoot"`); in both
//!   forms a string value is read as a CSV cell is (JSON when it parses, else an
//!   expression; empty: no answer). Members starting with `_` (`_files`) are
//!   PrairieLearn's own. `params` are the variables: a
//!   member named after a problem id holding an object gives that problem's variables,
//!   otherwise each problem takes its variables by name from `params` itself (other
//!   members are the question's own and ignored); a variable `params` leaves out is
//!   drawn for `params.student`, else for `variant_seed`;
//! * `ROOT/student/`: the submitted files; `answers.json|toml|csv` there is read when
//!   `submitted_answers` has no answer;
//! * writes `ROOT/results/results.json` (the directory is made: PrairieLearn does not make
//!   it): `{"gradable": true, "score": points / max in [0, 1], "message", "output",
//!   "tests": [{"name": "q1 /system", "description": the problem's title, "points",
//!   "max_points", "message": the feedback, "output": the verdict}]}`, or
//!   `{"gradable": false, "message", "format_errors": [...]}` when the submission cannot
//!   be read at all (no points awarded or lost, no attempt used). The file stays under
//!   PrairieLearn's 1 MB limit (test outputs are dropped, then messages shortened).

use std::io;
use std::path::Path;

use serde_json::{Map, Value, json};

use super::{
    Course, Outcome, Variant, gradescope::find_submission, points_text, read_text, round_points,
    summary, test_name, write_results,
};

/// PrairieLearn refuses results larger than this (bytes).
pub const MAX_RESULTS_BYTES: usize = 1024 * 1024;

/// Grades the submission under `root` and writes `root/results/results.json`; returns the
/// results written. `problems` limits grading to those problem ids (a question that asks
/// part of the assignment); `None` grades every problem.
pub fn run(
    course: Result<&dyn Course, String>,
    root: &Path,
    problems: Option<&[String]>,
) -> io::Result<Value> {
    let results = match course {
        Err(why) => not_gradable(&format!(
            "the grader is misconfigured (not a problem of your submission; please tell the course staff): {why}"
        )),
        Ok(course) => match grade(course, root, problems) {
            Ok(o) => results_of(&o),
            Err(why) => not_gradable(&format!("your submission could not be graded: {why}")),
        },
    };
    let results = fit(results);
    write_results(root, &results)?;
    Ok(results)
}

fn grade(course: &dyn Course, root: &Path, problems: Option<&[String]>) -> Result<Outcome, String> {
    let text = read_text(&root.join("data").join("data.json"), "data/data.json")?;
    let data: Value =
        serde_json::from_str(&text).map_err(|e| format!("data/data.json is not JSON ({e})"))?;
    let Value::Object(data) = data else {
        return Err("data/data.json is not a JSON object".into());
    };
    if let Some(p) = problems {
        let known: Vec<String> = course.variables().into_iter().map(|(id, _)| id).collect();
        if let Some(bad) = p.iter().find(|id| !known.contains(id)) {
            return Err(format!(
                "--problem {bad} is not a problem of {} (problems: {})",
                course.id(),
                known.join(", ")
            ));
        }
    }
    let params = match data.get("params") {
        None | Some(Value::Null) => Map::new(),
        Some(Value::Object(m)) => m.clone(),
        Some(_) => return Err("data.json: params is not an object".into()),
    };
    let answers = answers_of(course, root, &data)?;
    let explicit = explicit_variables(course, &params, problems);
    let seed = data.get("variant_seed").map(|v| match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    });
    let (student, label) = match (params.get("student").and_then(Value::as_str), seed) {
        (Some(s), _) => (s.to_string(), format!("student {s}")),
        (None, Some(seed)) => (seed.clone(), format!("PrairieLearn variant {seed}")),
        (None, None) => (
            "prairielearn".to_string(),
            "PrairieLearn params".to_string(),
        ),
    };
    let variant = Variant {
        student: &student,
        explicit: Some(&explicit),
    };
    let mut o = course.grade(variant, &answers, problems)?;
    o.label = label;
    Ok(o)
}

/// The answers: `submitted_answers` (nested per problem or flat), else the answers file
/// under `ROOT/student/`.
fn answers_of(
    course: &dyn Course,
    root: &Path,
    data: &Map<String, Value>,
) -> Result<Map<String, Value>, String> {
    let submitted = match data.get("submitted_answers") {
        None | Some(Value::Null) => Map::new(),
        Some(Value::Object(m)) => m.clone(),
        Some(_) => return Err("data.json: submitted_answers is not an object".into()),
    };
    // both forms go through one reader: nested answers are flattened to the flat names
    // first (a system object stays whole), so a string is read the same way in either
    let mut flat = Map::new();
    for (k, v) in submitted {
        if !k.starts_with('_') {
            flatten_into(&k, v, &mut flat);
        }
    }
    let nested = if flat.is_empty() {
        Map::new()
    } else {
        course.answers_from_flat(&flat)?
    };
    if !nested.is_empty() {
        return Ok(nested);
    }
    let dir = root.join("student");
    let (path, format) = find_submission(&dir)
        .map_err(|e| format!("submitted_answers has no answer, and in student/: {e}"))?;
    let name = path
        .strip_prefix(root)
        .unwrap_or(&path)
        .display()
        .to_string();
    let text = read_text(&path, &name)?;
    let sub = course
        .parse_submission(&text, format, None)
        .map_err(|e| format!("{name}: {e}"))?;
    Ok(sub.answers)
}

/// `v` under the flat name `prefix`: objects member by member (`q5.info.overshoot`),
/// except a system object (it has `num`, `den`, `expr`, `zeros`, `poles` or `gain`), which
/// is one answer.
fn flatten_into(prefix: &str, v: Value, out: &mut Map<String, Value>) {
    const SYSTEM: [&str; 6] = ["num", "den", "expr", "zeros", "poles", "gain"];
    match v {
        // an empty object answers nothing
        Value::Object(o) if o.is_empty() => {}
        Value::Object(o) if !SYSTEM.iter().any(|k| o.contains_key(*k)) => {
            for (k, x) in o {
                flatten_into(&format!("{prefix}.{k}"), x, out);
            }
        }
        other => {
            out.insert(prefix.to_string(), other);
        }
    }
}

/// Each graded problem's variables from `params` (per problem id, else by name).
fn explicit_variables(
    course: &dyn Course,
    params: &Map<String, Value>,
    problems: Option<&[String]>,
) -> Map<String, Value> {
    let mut out = Map::new();
    for (id, names) in course.variables() {
        if problems.is_some_and(|p| !p.contains(&id)) {
            continue;
        }
        let vars = match params.get(&id) {
            Some(Value::Object(m)) => m.clone(),
            _ => names
                .iter()
                .filter_map(|n| params.get(n).map(|v| (n.clone(), v.clone())))
                .collect(),
        };
        out.insert(id, Value::Object(vars));
    }
    out
}

/// The results of a graded submission.
pub fn results_of(o: &Outcome) -> Value {
    let mut tests = Vec::new();
    for p in &o.problems {
        for f in &p.fields {
            let mut t = json!({
                "name": test_name(&p.id, &f.field),
                "points": round_points(f.points),
                "max_points": round_points(f.max_points),
                "message": f.message,
                "output": format!("verdict: {}", f.verdict),
            });
            if let (Some(title), Some(m)) = (&p.title, t.as_object_mut()) {
                m.insert("description".into(), Value::String(title.clone()));
            }
            tests.push(t);
        }
    }
    let score = if o.max_score > 0.0 {
        (o.score / o.max_score).clamp(0.0, 1.0)
    } else {
        0.0
    };
    json!({
        "gradable": true,
        "score": score,
        "message": format!("{} of {} points.", points_text(o.score), points_text(o.max_score)),
        "output": summary(o),
        "tests": tests,
    })
}

/// `gradable: false` with the reason as `message` and `format_errors`.
pub fn not_gradable(why: &str) -> Value {
    json!({
        "gradable": false,
        "message": why,
        "format_errors": [why],
    })
}

/// Keeps the results under [`MAX_RESULTS_BYTES`]: drops the tests' `output`, then cuts
/// every message to 200 characters, then drops the tests (the score stays).
pub fn fit(mut v: Value) -> Value {
    let size = |v: &Value| serde_json::to_string_pretty(v).map_or(usize::MAX, |s| s.len() + 1);
    if size(&v) <= MAX_RESULTS_BYTES {
        return v;
    }
    let note = "results shortened to PrairieLearn's 1 MB limit";
    let tests_mut = |v: &mut Value| {
        v.get_mut("tests")
            .and_then(Value::as_array_mut)
            .map(std::mem::take)
    };
    if let Some(mut tests) = tests_mut(&mut v) {
        for t in &mut tests {
            if let Some(o) = t.as_object_mut() {
                o.remove("output");
            }
        }
        v["tests"] = Value::Array(tests);
    }
    v["output"] = Value::String(note.into());
    if size(&v) <= MAX_RESULTS_BYTES {
        return v;
    }
    if let Some(mut tests) = tests_mut(&mut v) {
        for t in &mut tests {
            if let Some(Value::String(m)) = t.get_mut("message")
                && m.chars().count() > 200
            {
                *m = m.chars().take(200).collect::<String>() + "...";
            }
        }
        v["tests"] = Value::Array(tests);
    }
    if size(&v) <= MAX_RESULTS_BYTES {
        return v;
    }
    v["tests"] = json!([]);
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn not_gradable_has_the_reason_twice() {
        let v = not_gradable("data/data.json is not JSON (EOF)");
        assert_eq!(
            v,
            json!({"gradable": false, "message": "data/data.json is not JSON (EOF)",
                   "format_errors": ["data/data.json is not JSON (EOF)"]})
        );
    }

    #[test]
    fn oversized_results_are_cut_to_the_limit_keeping_the_score() {
        let big = "x".repeat(3000);
        let tests: Vec<Value> = (0..1000)
            .map(|i| json!({"name": format!("t{i}"), "points": 1, "max_points": 1, "message": big, "output": big}))
            .collect();
        let v = fit(
            json!({"gradable": true, "score": 0.5, "message": "m", "output": "o", "tests": tests}),
        );
        let text = serde_json::to_string_pretty(&v).unwrap();
        assert!(text.len() < MAX_RESULTS_BYTES, "{}", text.len());
        assert_eq!(v["score"], 0.5);
        assert_eq!(v["tests"].as_array().unwrap().len(), 1000);
        assert!(v["tests"][0].get("output").is_none());
        assert_eq!(
            v["tests"][0]["message"].as_str().unwrap().chars().count(),
            203
        );
        let small = json!({"gradable": true, "score": 1.0, "tests": []});
        assert_eq!(fit(small.clone()), small);
    }
}
