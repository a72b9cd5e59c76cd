//! The assignment core as a platform [`Course`]: submissions read by
//! [`Submission`]'s readers, grading by [`grade_student`] (grade's verdicts), nothing
//! graded here.

use std::collections::BTreeMap;

use serde_json::{Map, Value};

use super::{
    Asked, Course, FieldOutcome, Outcome, ParsedSubmission, ProblemOutcome, SubmissionFormat,
    Variant, round_points,
};
use crate::api::Limits;
use crate::assignment::file::{FileError, json_text, toml_to_json};
use crate::assignment::{Assignment, StudentResult, Submission, grade_student};

/// An assignment with the limits its grading runs under.
pub struct Graded<'a> {
    /// The validated assignment.
    pub assignment: &'a Assignment,
    /// Request limits (the work budget of every grade).
    pub limits: &'a Limits,
}

/// A core error as one sentence: the line (TOML/CSV) when known, the pointer, the
/// message; no file name (the platform names the file).
fn sentence(e: &FileError) -> String {
    let mut s = String::new();
    if let Some(l) = e.line {
        s.push_str(&format!("line {l}: "));
    }
    match e.error.field.as_deref() {
        Some(p) if !p.is_empty() => s.push_str(&format!("{p}: {}", e.error.message)),
        _ => s.push_str(&e.error.message),
    }
    s
}

/// The submission schema from a parsed value: `student` may be left out when the platform
/// knows the student.
fn submission_of(mut v: Value, student: Option<&str>) -> Result<Submission, String> {
    if let (Value::Object(o), Some(s)) = (&mut v, student) {
        o.entry("student")
            .or_insert_with(|| Value::String(s.to_string()));
    }
    Submission::from_json(&v).map_err(|e| match e.field.as_deref() {
        Some(p) if !p.is_empty() => format!("{p}: {}", e.message),
        _ => e.message,
    })
}

/// A CSV field written so that the class-CSV reader reads `v` back: strings as they are,
/// anything else as its JSON text.
fn csv_field(v: &Value) -> String {
    let s = match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    if s.contains([',', '"', '\n', '\r']) || s.trim() != s {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s
    }
}

impl Course for Graded<'_> {
    fn id(&self) -> &str {
        &self.assignment.id
    }

    fn asked(&self) -> Vec<Asked> {
        self.assignment
            .problems
            .iter()
            .flat_map(|p| {
                p.ask.iter().map(|a| Asked {
                    problem: p.id.clone(),
                    title: p.title.clone(),
                    field: a.pointer.clone(),
                    points: a.points,
                })
            })
            .collect()
    }

    fn variables(&self) -> Vec<(String, Vec<String>)> {
        self.assignment
            .problems
            .iter()
            .map(|p| {
                (
                    p.id.clone(),
                    p.variables.iter().map(|v| v.name.clone()).collect(),
                )
            })
            .collect()
    }

    fn parse_submission(
        &self,
        text: &str,
        format: SubmissionFormat,
        student: Option<&str>,
    ) -> Result<ParsedSubmission, String> {
        let sub = match format {
            SubmissionFormat::Json => {
                let (v, _) = json_text(text, None).map_err(|e| sentence(&e))?;
                submission_of(v, student)?
            }
            SubmissionFormat::Toml => {
                let (v, lines) = toml_to_json(text, None).map_err(|e| sentence(&e))?;
                submission_of(v, student).map_err(|e| {
                    // the line of the member the error names, when the TOML has one
                    let ptr = e.split(": ").next().unwrap_or("");
                    match lines.line_of(ptr) {
                        Some(l) if ptr.starts_with('/') => format!("line {l}: {e}"),
                        _ => e,
                    }
                })?
            }
            SubmissionFormat::Csv => {
                let mut rows = Submission::class_csv(text, None).map_err(|e| sentence(&e))?;
                let pick = match student {
                    Some(s) => rows.iter().position(|r| r.student == s),
                    None => None,
                };
                match (pick, rows.len()) {
                    (Some(i), _) => rows.swap_remove(i),
                    (None, 1) => rows.remove(0),
                    (None, 0) => return Err("the CSV has no row of answers".into()),
                    (None, n) => {
                        return Err(format!(
                            "the CSV has {n} rows and none for {}; give one row",
                            student.unwrap_or("this student")
                        ));
                    }
                }
            }
        };
        Ok(ParsedSubmission {
            student: Some(sub.student),
            answers: sub.answers.into_iter().collect(),
        })
    }

    fn answers_from_flat(&self, flat: &Map<String, Value>) -> Result<Map<String, Value>, String> {
        // flat names are class-CSV columns: read them through the class-CSV reader (one row)
        let mut header = String::from("student");
        let mut row = String::from("flat");
        for (k, v) in flat {
            header.push(',');
            header.push_str(&csv_field(&Value::String(k.clone())));
            row.push(',');
            row.push_str(&csv_field(v));
        }
        let text = format!("{header}\n{row}\n");
        let mut rows = Submission::class_csv(&text, None).map_err(|e| {
            let m = match e.error.field.as_deref() {
                Some(p) if !p.is_empty() => format!("{p}: {}", e.error.message),
                _ => e.error.message.clone(),
            };
            format!(
                "submitted_answers: {}",
                m.replace("column '", "answer name '")
            )
        })?;
        Ok(rows
            .pop()
            .map(|s| s.answers.into_iter().collect())
            .unwrap_or_default())
    }

    fn grade(
        &self,
        variant: Variant<'_>,
        answers: &Map<String, Value>,
        problems: Option<&[String]>,
    ) -> Result<Outcome, String> {
        let filtered;
        let a = match problems {
            None => self.assignment,
            Some(ids) => {
                let mut b = self.assignment.clone();
                b.problems.retain(|p| ids.contains(&p.id));
                filtered = b;
                &filtered
            }
        };
        // explicit variables that do not fit (a name the problem does not have, a value
        // that is not a number or a string) make the whole submission ungradable: the
        // platform's configuration is wrong, not the student's answers
        if let Some(explicit) = variant.explicit {
            for p in &a.problems {
                a.variables_with(variant.student, p, Some(explicit))
                    .map_err(|e| match e.field.as_deref() {
                        Some(f) if !f.is_empty() => format!("params{f}: {}", e.message),
                        _ => format!("params: {}", e.message),
                    })?;
            }
        }
        let sub = Submission {
            student: variant.student.to_string(),
            // answers to problems of the assignment that are not graded here are left out
            // (not reported as unknown problems)
            answers: answers
                .iter()
                .filter(|(k, _)| a.problem(k).is_some() || self.assignment.problem(k).is_none())
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect::<BTreeMap<_, _>>(),
            source: None,
        };
        let r = grade_student(a, &sub, variant.explicit, self.limits);
        Ok(outcome(a, &r))
    }
}

/// A core result as the platforms show it.
pub fn outcome(a: &Assignment, r: &StudentResult) -> Outcome {
    let mut notes = Vec::new();
    let problems = r
        .problems
        .iter()
        .map(|p| {
            let problem = a.problem(&p.id);
            if let Some(e) = &p.error {
                notes.push(format!("{} was not graded: {}", p.id, e.message));
            }
            ProblemOutcome {
                id: p.id.clone(),
                title: problem.and_then(|x| x.title_for(&p.variables)),
                score: round_points(p.score),
                max_score: round_points(p.max_score),
                fields: p
                    .fields
                    .iter()
                    .map(|f| FieldOutcome {
                        field: f.grade.field.clone(),
                        points: f.points,
                        max_points: f.max_points,
                        verdict: f.grade.verdict.clone(),
                        message: f.grade.message.clone(),
                    })
                    .collect(),
            }
        })
        .collect();
    for u in &r.unmatched {
        let at = if u.field.is_empty() {
            u.problem.clone()
        } else {
            format!("{} {}", u.problem, u.field)
        };
        notes.push(format!("{at} was not graded: {}", u.message));
    }
    Outcome {
        student: r.student.clone(),
        label: format!("student {}", r.student),
        assignment: r.assignment.clone(),
        score: round_points(r.score),
        max_score: round_points(r.max_score),
        problems,
        notes,
    }
}
