//! Gradescope's autograder (docs/PLATFORMS.md, "Gradescope").
//!
//! Layout (the harness prepares it; the working directory is ROOT, `/autograder`):
//!
//! * `ROOT/submission/`: the student's files. pulso reads `answers.json`, else
//!   `answers.toml`, else `answers.csv`; failing those, the one `.json`/`.toml`/`.csv` file
//!   in the submission (two levels deep at most, for uploads that keep a folder);
//! * `ROOT/submission_metadata.json`: `users[0].email` is the student whose variant is
//!   graded (the id the sheets were made for); a group submission is graded for its first
//!   member. Without a usable metadata file the submission's own `student` is used;
//! * writes `ROOT/results/results.json`: `score` (the points earned; it overrides the sum
//!   of the tests), `output`, `output_format`/`test_output_format`/`test_name_format`
//!   `"text"` (feedback may contain `<`), `visibility: "visible"`, and one test per asked
//!   field `{"name": "q1 /system", "number": "1.1", "score", "max_score", "status":
//!   "passed"|"failed", "output": the feedback, "visibility": "visible"}`. No
//!   `execution_time`: it is optional, and leaving it out keeps a regrade's file
//!   identical.

use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use serde_json::{Value, json};

use super::{
    Course, Outcome, SubmissionFormat, Variant, points_text, read_text, round_points, summary,
    test_name, write_results,
};

/// The submission file names tried first, in order.
pub const ANSWER_FILES: [&str; 3] = ["answers.json", "answers.toml", "answers.csv"];

/// Grades the submission under `root` and writes `root/results/results.json`; returns the
/// results written. `course` is the loaded assignment, or why it could not be loaded.
pub fn run(course: Result<&dyn Course, String>, root: &Path) -> io::Result<Value> {
    let results = match course {
        Err(why) => misconfigured(&why),
        Ok(course) => match grade(course, root) {
            Ok(o) => results_of(&o),
            Err(why) => unreadable(course, &why),
        },
    };
    write_results(root, &results)?;
    Ok(results)
}

/// Reads and grades; the error is the sentence the student sees.
fn grade(course: &dyn Course, root: &Path) -> Result<Outcome, String> {
    let email = metadata_email(root);
    let (path, format) = find_submission(&root.join("submission"))?;
    let name = path
        .strip_prefix(root)
        .unwrap_or(&path)
        .display()
        .to_string();
    let text = read_text(&path, &name)?;
    let sub = course
        .parse_submission(&text, format, email.as_ref().ok().map(String::as_str))
        .map_err(|e| format!("{name}: {e}"))?;
    let mut notes = Vec::new();
    let student = match (&email, &sub.student) {
        (Ok(e), Some(s)) if s.trim() != e => {
            notes.push(format!(
                "{name} names the student '{s}'; graded for the Gradescope account {e}"
            ));
            e.clone()
        }
        (Ok(e), _) => e.clone(),
        (Err(why), Some(s)) if !s.trim().is_empty() => {
            notes.push(format!(
                "{why}: graded for the student {name} names, {}",
                s.trim()
            ));
            s.trim().to_string()
        }
        (Err(why), _) => {
            return Err(format!(
                "cannot tell whose variant to grade: {why}, and {name} has no \"student\""
            ));
        }
    };
    let mut o = course.grade(
        Variant {
            student: &student,
            explicit: None,
        },
        &sub.answers,
        None,
    )?;
    o.notes.splice(0..0, notes);
    Ok(o)
}

/// `users[0].email` of `ROOT/submission_metadata.json`, or why not.
pub fn metadata_email(root: &Path) -> Result<String, String> {
    let text = read_text(
        &root.join("submission_metadata.json"),
        "submission_metadata.json",
    )?;
    let v: Value = serde_json::from_str(&text)
        .map_err(|e| format!("submission_metadata.json is not JSON ({e})"))?;
    match v.pointer("/users/0/email").and_then(Value::as_str) {
        Some(e) if !e.trim().is_empty() => Ok(e.trim().to_string()),
        _ => Err("submission_metadata.json has no users[0].email".into()),
    }
}

/// The submission file under `dir` and its format, or what was found instead.
pub fn find_submission(dir: &Path) -> Result<(PathBuf, SubmissionFormat), String> {
    for name in ANSWER_FILES {
        let p = dir.join(name);
        if p.is_file()
            && let Some(f) = SubmissionFormat::of_path(&p)
        {
            return Ok((p, f));
        }
    }
    let mut all = Vec::new();
    collect(dir, dir, 0, &mut all);
    all.sort();
    let usable: Vec<&PathBuf> = all
        .iter()
        .filter(|p| SubmissionFormat::of_path(p).is_some())
        .collect();
    match usable.as_slice() {
        [one] => {
            let p = dir.join(one);
            let f = SubmissionFormat::of_path(&p).unwrap_or(SubmissionFormat::Json);
            Ok((p, f))
        }
        [] => {
            let found = if all.is_empty() {
                "the submission is empty".to_string()
            } else {
                let names: Vec<String> = all
                    .iter()
                    .take(10)
                    .map(|p| p.display().to_string())
                    .collect();
                format!("the submission has {}", names.join(", "))
            };
            Err(format!(
                "no answers file: submit answers.json (or answers.toml, answers.csv); {found}"
            ))
        }
        many => {
            let names: Vec<String> = many.iter().map(|p| p.display().to_string()).collect();
            Err(format!(
                "more than one answers file ({}); submit one, named answers.json, answers.toml or answers.csv",
                names.join(", ")
            ))
        }
    }
}

/// Files under `dir` (relative to `base`), two levels deep at most, hidden ones skipped.
fn collect(base: &Path, dir: &Path, depth: usize, out: &mut Vec<PathBuf>) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if e.file_name().to_string_lossy().starts_with('.') {
            continue;
        }
        if p.is_dir() {
            if depth < 1 {
                collect(base, &p, depth + 1, out);
            }
        } else if let Ok(rel) = p.strip_prefix(base) {
            out.push(rel.to_path_buf());
        }
    }
}

fn test(name: String, number: String, score: f64, max: f64, passed: bool, output: String) -> Value {
    json!({
        "name": name,
        "number": number,
        "score": round_points(score),
        "max_score": round_points(max),
        "status": if passed { "passed" } else { "failed" },
        "output": output,
        "visibility": "visible",
    })
}

/// The results of a graded submission.
pub fn results_of(o: &Outcome) -> Value {
    let mut tests = Vec::new();
    for (i, p) in o.problems.iter().enumerate() {
        for (j, f) in p.fields.iter().enumerate() {
            let passed = f.verdict == "correct";
            tests.push(test(
                test_name(&p.id, &f.field),
                format!("{}.{}", i + 1, j + 1),
                f.points,
                f.max_points,
                passed,
                f.message.clone(),
            ));
        }
    }
    json!({
        "score": round_points(o.score),
        "output": summary(o),
        "output_format": "text",
        "test_output_format": "text",
        "test_name_format": "text",
        "visibility": "visible",
        "tests": tests,
        "extra_data": {"assignment": o.assignment, "student": o.student},
    })
}

/// The results of a submission that cannot be read: score 0, the reason in `output`, and
/// every asked field as a failed test with 0 points.
pub fn unreadable(course: &dyn Course, why: &str) -> Value {
    let asked = course.asked();
    let max: f64 = asked.iter().map(|a| a.points).sum();
    let mut tests = Vec::new();
    let mut problem_no = 0;
    let mut field_no = 0;
    let mut last: Option<&str> = None;
    for a in &asked {
        if last != Some(a.problem.as_str()) {
            problem_no += 1;
            field_no = 0;
            last = Some(a.problem.as_str());
        }
        field_no += 1;
        tests.push(test(
            test_name(&a.problem, &a.field),
            format!("{problem_no}.{field_no}"),
            0.0,
            a.points,
            false,
            "not graded: the submission could not be read (see the top of the results)".into(),
        ));
    }
    json!({
        "score": 0.0,
        "output": format!(
            "{}: your submission could not be graded: {why}.\n0 of {} points.\n",
            course.id(),
            points_text(max)
        ),
        "output_format": "text",
        "test_output_format": "text",
        "test_name_format": "text",
        "visibility": "visible",
        "tests": tests,
    })
}

/// The results when the assignment file itself does not load: the teacher's error.
pub fn misconfigured(why: &str) -> Value {
    json!({
        "score": 0.0,
        "output": format!(
            "The autograder is misconfigured (not a problem of your submission; please tell the course staff): {why}\n"
        ),
        "output_format": "text",
        "visibility": "visible",
        "tests": [],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("pulso-gs-{tag}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn the_answers_file_is_found_by_name_then_by_extension() {
        let d = dir("find");
        assert_eq!(
            find_submission(&d).unwrap_err(),
            "no answers file: submit answers.json (or answers.toml, answers.csv); the submission is empty"
        );
        fs::write(d.join("notes.txt"), "hi").unwrap();
        let e = find_submission(&d).unwrap_err();
        assert!(e.ends_with("the submission has notes.txt"), "{e}");
        fs::create_dir_all(d.join("hw3")).unwrap();
        fs::write(d.join("hw3/mine.toml"), "").unwrap();
        assert_eq!(
            find_submission(&d).unwrap(),
            (d.join("hw3/mine.toml"), SubmissionFormat::Toml)
        );
        fs::write(d.join("other.csv"), "").unwrap();
        let e = find_submission(&d).unwrap_err();
        assert!(
            e.starts_with("more than one answers file (hw3/mine.toml, other.csv)"),
            "{e}"
        );
        fs::write(d.join("answers.csv"), "").unwrap();
        fs::write(d.join("answers.json"), "").unwrap();
        assert_eq!(
            find_submission(&d).unwrap(),
            (d.join("answers.json"), SubmissionFormat::Json)
        );
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn the_student_comes_from_users_0_email() {
        let d = dir("meta");
        assert_eq!(
            metadata_email(&d).unwrap_err(),
            "submission_metadata.json cannot be opened: no such file"
        );
        fs::write(d.join("submission_metadata.json"), "{\"users\": []}").unwrap();
        assert_eq!(
            metadata_email(&d).unwrap_err(),
            "submission_metadata.json has no users[0].email"
        );
        fs::write(
            d.join("submission_metadata.json"),
            r#"{"id": 1, "users": [{"email": " ana@uni.edu ", "id": 7, "name": "Ana"}, {"email": "b@uni.edu"}]}"#,
        )
        .unwrap();
        assert_eq!(metadata_email(&d).unwrap(), "ana@uni.edu");
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_misconfigured_assignment_still_gives_a_valid_file() {
        let d = dir("bad");
        let r = run(Err("tarea.toml: line 3: unknown op 'c2x'".into()), &d).unwrap();
        let back: Value =
            serde_json::from_str(&fs::read_to_string(d.join("results/results.json")).unwrap())
                .unwrap();
        assert_eq!(back, r);
        assert_eq!(r["score"], 0.0);
        assert_eq!(r["tests"], json!([]));
        assert!(
            r["output"]
                .as_str()
                .unwrap()
                .contains("line 3: unknown op 'c2x'")
        );
        fs::remove_dir_all(&d).unwrap();
    }
}
