//! Submissions: one per student as JSON or TOML
//! (`{"student": "...", "answers": {"q1": {"system": "..."}, ...}}`), or a whole class as
//! CSV (an LMS quiz export): a `student` column and one column per answered field, the
//! problem id and the field's path joined by dots (`q1.system`, `q4.info.overshoot`). A
//! cell is read as JSON when it parses as JSON, else as a string (an expression); an empty
//! cell is no answer. A roster is a CSV with a `student` column (other columns ignored).

use std::collections::BTreeMap;
use std::path::Path;

use serde_json::Value;

use super::file::{self, FileError, Lines};
use super::validate::nest;
use crate::api::assignments::SubmissionFile;
use crate::api::decode_value;
use crate::error::{ApiError, ErrorKind, pointer_token};

/// One student's answers.
#[derive(Clone, Debug, PartialEq)]
pub struct Submission {
    /// The student id (the one the sheets were made for).
    pub student: String,
    /// Problem id -> its answer (grade's `answer` shape: a subset of the op's response).
    pub answers: BTreeMap<String, Value>,
    /// Where it came from (a file, `class.csv:7`), for messages.
    pub source: Option<String>,
}

fn csv_error(file: Option<&str>, line: Option<usize>, message: String) -> FileError {
    FileError {
        file: file.map(str::to_string),
        line,
        error: ApiError::new(ErrorKind::InvalidArgument, message),
    }
}

impl Submission {
    /// A submission from its JSON form (errors carry JSON pointers).
    pub fn from_json(v: &Value) -> Result<Submission, ApiError> {
        if !v.is_object() {
            return Err(ApiError::invalid(
                "",
                "a submission is an object {\"student\", \"answers\": {problem id: answer}}",
            ));
        }
        let f: SubmissionFile =
            decode_value(v.clone()).map_err(super::validate::at_unknown_member)?;
        if f.student.trim().is_empty() {
            return Err(ApiError::invalid("/student", "the student id is non-empty"));
        }
        for (pid, a) in &f.answers {
            if !a.is_object() {
                return Err(ApiError::invalid(
                    format!("/answers/{}", pointer_token(pid)),
                    format!(
                        "a problem's answer is an object with fields of its operation's response (e.g. {{\"system\": \"0.5/(z-0.5)\"}}), got {a}"
                    ),
                ));
            }
        }
        Ok(Submission {
            student: f.student,
            answers: f.answers,
            source: None,
        })
    }

    /// A submission file (`.toml`, else JSON); errors name the file and the line.
    pub fn from_path(path: &Path) -> Result<Submission, FileError> {
        let (v, lines) = file::read_path(path)?;
        Self::from_parsed(&v, &lines)
    }

    /// A submission from TOML text; `name` names it in errors.
    pub fn from_toml_str(text: &str, name: &str) -> Result<Submission, FileError> {
        let (v, lines) = file::toml_to_json(text, Some(name))?;
        Self::from_parsed(&v, &lines)
    }

    fn from_parsed(v: &Value, lines: &Lines) -> Result<Submission, FileError> {
        let mut s = Self::from_json(v).map_err(|e| lines.error(e))?;
        s.source = lines.file.clone();
        Ok(s)
    }

    /// The submissions of a class CSV (see the module documentation); `name` names the file
    /// in errors. Refused with the line: no `student` column, a column that is not
    /// `problem.field`, two columns for one field, a row without a student, a student twice.
    pub fn class_csv(text: &str, name: Option<&str>) -> Result<Vec<Submission>, FileError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .flexible(false)
            .from_reader(text.as_bytes());
        let headers = rdr
            .headers()
            .map_err(|e| {
                csv_error(
                    name,
                    e.position().map(|p| p.line() as usize),
                    format!("not valid CSV: {e}"),
                )
            })?
            .clone();
        let mut student_col = None;
        // column -> (problem, pointer within its answer)
        let mut cols: Vec<Option<(String, String)>> = Vec::with_capacity(headers.len());
        let mut seen: BTreeMap<(String, String), String> = BTreeMap::new();
        for h in headers.iter() {
            let h = h.trim();
            if h.eq_ignore_ascii_case("student") {
                if student_col.is_some() {
                    return Err(csv_error(name, Some(1), "two 'student' columns".into()));
                }
                student_col = Some(cols.len());
                cols.push(None);
                continue;
            }
            let parts: Vec<&str> = h.split('.').collect();
            if parts.len() < 2 || parts.iter().any(|p| p.is_empty()) {
                return Err(csv_error(
                    name,
                    Some(1),
                    format!(
                        "column '{h}' is neither 'student' nor problem.field (e.g. q1.system, q4.info.overshoot)"
                    ),
                ));
            }
            let pointer: String = parts[1..]
                .iter()
                .map(|p| format!("/{}", pointer_token(p)))
                .collect();
            let key = (parts[0].to_string(), pointer.clone());
            if let Some(other) = seen.insert(key, h.to_string()) {
                return Err(csv_error(
                    name,
                    Some(1),
                    format!("columns '{other}' and '{h}' are the same field"),
                ));
            }
            cols.push(Some((parts[0].to_string(), pointer)));
        }
        let Some(student_col) = student_col else {
            return Err(csv_error(
                name,
                Some(1),
                "the header has no 'student' column".into(),
            ));
        };
        let mut out: Vec<Submission> = Vec::new();
        let mut rows: BTreeMap<String, usize> = BTreeMap::new();
        for rec in rdr.records() {
            let rec = rec.map_err(|e| {
                csv_error(
                    name,
                    e.position().map(|p| p.line() as usize),
                    format!("not valid CSV: {e}"),
                )
            })?;
            let line = rec.position().map(|p| p.line() as usize);
            if rec.iter().all(|c| c.trim().is_empty()) {
                continue;
            }
            let student = rec.get(student_col).unwrap_or("").trim().to_string();
            if student.is_empty() {
                return Err(csv_error(name, line, "the row has no student id".into()));
            }
            if let Some(prev) = rows.insert(student.clone(), line.unwrap_or(0)) {
                return Err(csv_error(
                    name,
                    line,
                    format!("student '{student}' is also on line {prev}; give one row per student"),
                ));
            }
            let mut leaves: BTreeMap<String, Vec<(String, Value)>> = BTreeMap::new();
            for (i, cell) in rec.iter().enumerate() {
                let Some(Some((problem, pointer))) = cols.get(i) else {
                    continue;
                };
                let cell = cell.trim();
                if cell.is_empty() {
                    continue;
                }
                let v = serde_json::from_str::<Value>(cell)
                    .unwrap_or_else(|_| Value::String(cell.to_string()));
                leaves
                    .entry(problem.clone())
                    .or_default()
                    .push((pointer.clone(), v));
            }
            out.push(Submission {
                student,
                answers: leaves.into_iter().map(|(p, l)| (p, nest(&l))).collect(),
                source: Some(match (name, line) {
                    (Some(n), Some(l)) => format!("{n}:{l}"),
                    (None, Some(l)) => format!("line {l}"),
                    (n, None) => n.unwrap_or("CSV").to_string(),
                }),
            });
        }
        Ok(out)
    }
}

/// The students of a class, in roster order.
#[derive(Clone, Debug, PartialEq)]
pub struct Roster {
    /// Student ids.
    pub students: Vec<String>,
}

impl Roster {
    /// A roster CSV: a `student` column (other columns are ignored); a student listed twice
    /// is an error with its line.
    pub fn from_csv(text: &str, name: Option<&str>) -> Result<Roster, FileError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut rdr = csv::ReaderBuilder::new()
            .flexible(true)
            .from_reader(text.as_bytes());
        let headers = rdr
            .headers()
            .map_err(|e| csv_error(name, Some(1), format!("not valid CSV: {e}")))?
            .clone();
        let Some(col) = headers
            .iter()
            .position(|h| h.trim().eq_ignore_ascii_case("student"))
        else {
            return Err(csv_error(
                name,
                Some(1),
                "the roster's header has no 'student' column".into(),
            ));
        };
        let mut students = Vec::new();
        let mut seen: BTreeMap<String, usize> = BTreeMap::new();
        for rec in rdr.records() {
            let rec = rec.map_err(|e| {
                csv_error(
                    name,
                    e.position().map(|p| p.line() as usize),
                    format!("not valid CSV: {e}"),
                )
            })?;
            let line = rec.position().map_or(0, |p| p.line() as usize);
            let s = rec.get(col).unwrap_or("").trim();
            if s.is_empty() {
                continue;
            }
            if let Some(prev) = seen.insert(s.to_string(), line) {
                return Err(csv_error(
                    name,
                    Some(line),
                    format!("student '{s}' is also on line {prev}"),
                ));
            }
            students.push(s.to_string());
        }
        Ok(Roster { students })
    }
}

/// Every leaf of an answer object that is not in `asked` (pointers): `(pointer, why)`.
pub fn unasked(answer: &Value, asked: &[&str], ptr: &str, out: &mut Vec<String>) {
    if asked.contains(&ptr) {
        return;
    }
    let below = |p: &str| asked.iter().any(|a| a.starts_with(&format!("{p}/")));
    match answer {
        Value::Object(o) if ptr.is_empty() || below(ptr) => {
            for (k, v) in o {
                unasked(v, asked, &format!("{ptr}/{}", pointer_token(k)), out);
            }
        }
        _ => out.push(ptr.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn class_csv_reads_json_cells_strings_and_nested_fields() {
        let text = "\u{feff}student,q1.system,q2.gain_margin_db,q2.stable,q4.info.overshoot\n\
                    ana,\"0.5/(z-0.5)\",6.2,true,16.3\n\
                    bo,,\"[1, 2]\",,\n";
        let subs = Submission::class_csv(text, Some("c.csv")).unwrap();
        assert_eq!(subs.len(), 2);
        assert_eq!(subs[0].student, "ana");
        assert_eq!(subs[0].answers["q1"], json!({"system": "0.5/(z-0.5)"}));
        assert_eq!(
            subs[0].answers["q2"],
            json!({"gain_margin_db": 6.2, "stable": true})
        );
        assert_eq!(subs[0].answers["q4"], json!({"info": {"overshoot": 16.3}}));
        assert_eq!(subs[0].source.as_deref(), Some("c.csv:2"));
        assert_eq!(subs[1].answers.len(), 1);
        assert_eq!(subs[1].answers["q2"], json!({"gain_margin_db": [1, 2]}));
    }

    #[test]
    fn class_csv_errors_name_the_line() {
        let e = Submission::class_csv("q1.system\n1\n", Some("c.csv")).unwrap_err();
        assert_eq!(
            (e.line, e.to_string().contains("no 'student' column")),
            (Some(1), true)
        );
        let e = Submission::class_csv("student,system\nana,1\n", None).unwrap_err();
        assert!(e.to_string().contains("column 'system' is neither"), "{e}");
        let e = Submission::class_csv("student,q1.a\nana,1\nbo,2\nana,3\n", None).unwrap_err();
        assert_eq!(e.line, Some(4));
        assert!(e.to_string().contains("also on line 2"), "{e}");
        let e = Submission::class_csv("student,q1.a\nana,1,2\n", None).unwrap_err();
        assert_eq!(e.line, Some(2));
        let e = Submission::class_csv("student,q1.a\n,1\n", None).unwrap_err();
        assert_eq!(e.line, Some(2));
        let e = Submission::class_csv("student,q1.a, q1.a\nana,1,2\n", None).unwrap_err();
        assert!(
            e.to_string()
                .contains("columns 'q1.a' and 'q1.a' are the same field"),
            "{e}"
        );
        let e = Submission::class_csv("student,q1.\nana,1\n", None).unwrap_err();
        assert!(e.to_string().contains("column 'q1.' is neither"), "{e}");
        // a quoted cell may hold commas, quotes and newlines; the row's line is its first
        let subs = Submission::class_csv(
            "student,q1.system\n\"ana\",\"{\"\"num\"\": [1], \"\"den\"\": [1, -0.5],\n \"\"ts\"\": 1}\"\nbo,2/z\n",
            Some("c.csv"),
        )
        .unwrap();
        assert_eq!(
            subs[0].answers["q1"],
            json!({"system": {"num": [1], "den": [1, -0.5], "ts": 1}})
        );
        assert_eq!(subs[1].source.as_deref(), Some("c.csv:4"));
    }

    #[test]
    fn rosters_take_the_student_column_and_refuse_repeats() {
        let r = Roster::from_csv("name,Student\nAna,ana\nBo,bo\n,\n", None).unwrap();
        assert_eq!(r.students, vec!["ana".to_string(), "bo".to_string()]);
        let e = Roster::from_csv("student\nana\nana\n", Some("r.csv")).unwrap_err();
        assert_eq!(e.line, Some(3));
        let e = Roster::from_csv("name\nana\n", Some("r.csv")).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("r.csv:1: the roster's header has no 'student' column"),
            "{e}"
        );
    }

    #[test]
    fn unasked_leaves_are_listed() {
        let mut out = Vec::new();
        unasked(
            &json!({"system": "1/z", "info": {"overshoot": 1, "x": 2}, "poles": []}),
            &["/system", "/info/overshoot"],
            "",
            &mut out,
        );
        assert_eq!(out, vec!["/info/x".to_string(), "/poles".to_string()]);
    }
}
