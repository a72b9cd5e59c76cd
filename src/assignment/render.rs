//! What the teacher hands out and gets back: a student's sheet (the statements with their
//! numbers; Markdown, HTML or JSON), the key (the answers; Markdown, or JSON in the shape
//! of a submission, so the key itself grades full marks), the CSV gradebook, and a
//! Markdown feedback page per student whose wording is grade's own messages.

use serde::Serialize;
use serde_json::{Map, Value};

use super::grade::StudentResult;
use super::substitute::text_of;
use super::validate::{nest, reference};
use super::{Assignment, Problem};
use crate::api::Limits;
use crate::core::system::display::format_sig;
use crate::error::ApiError;

/// One asked field on a sheet.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq, utoipa::ToSchema)]
pub struct SheetField {
    /// Its JSON pointer into the op's response (the answer's shape).
    pub field: String,
    /// Its points.
    pub points: f64,
}

/// One problem of a student's sheet.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq, utoipa::ToSchema)]
pub struct SheetProblem {
    /// The problem's id (the key of its answers).
    pub id: String,
    /// Its title, with the student's numbers.
    pub title: Option<String>,
    /// Its statement, with the student's numbers.
    pub statement: Option<String>,
    /// The operation whose response shape the answers take.
    pub op: String,
    /// The asked fields and their points.
    pub ask: Vec<SheetField>,
    /// The student's variables.
    #[schema(value_type = Object)]
    pub variables: Map<String, Value>,
}

/// A student's sheet (`pulso assignment sheet --format json`).
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq, utoipa::ToSchema)]
pub struct Sheet {
    /// The assignment's id.
    pub assignment: String,
    /// Its title.
    pub title: Option<String>,
    /// The student id.
    pub student: String,
    /// The problems, in order.
    pub problems: Vec<SheetProblem>,
    /// Points possible.
    pub max_score: f64,
}

/// One problem of a key.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct KeyProblem {
    /// The problem.
    pub id: String,
    /// The student's variables.
    pub variables: Map<String, Value>,
    /// Per asked field: pointer, points, the reference value.
    pub fields: Vec<(String, f64, Value)>,
}

/// The sheet of `student` (`overrides` as in [`super::grade_student`]).
pub fn sheet(
    a: &Assignment,
    student: &str,
    overrides: Option<&Map<String, Value>>,
) -> Result<Sheet, ApiError> {
    let mut problems = Vec::with_capacity(a.problems.len());
    for p in &a.problems {
        let vars = a.variables_with(student, p, overrides)?;
        problems.push(SheetProblem {
            id: p.id.clone(),
            title: p.title_for(&vars),
            statement: p.statement_for(&vars),
            op: p.op.name().to_string(),
            ask: p
                .ask
                .iter()
                .map(|x| SheetField {
                    field: x.pointer.clone(),
                    points: x.points,
                })
                .collect(),
            variables: vars,
        });
    }
    Ok(Sheet {
        assignment: a.id.clone(),
        title: a.title.clone(),
        student: student.to_string(),
        problems,
        max_score: a.max_score(),
    })
}

/// The key of `student`: every problem's reference answers for their variables.
pub fn key(
    a: &Assignment,
    student: &str,
    overrides: Option<&Map<String, Value>>,
    limits: &Limits,
) -> Result<Vec<KeyProblem>, ApiError> {
    let mut out = Vec::with_capacity(a.problems.len());
    for (i, p) in a.problems.iter().enumerate() {
        let vars = a.variables_with(student, p, overrides)?;
        let r = reference(p, &vars, limits).map_err(|e| e.under(&format!("/problem/{i}")))?;
        let fields = p
            .ask
            .iter()
            .map(|x| {
                (
                    x.pointer.clone(),
                    x.points,
                    r.pointer(&x.pointer).cloned().unwrap_or(Value::Null),
                )
            })
            .collect();
        out.push(KeyProblem {
            id: p.id.clone(),
            variables: vars,
            fields,
        });
    }
    Ok(out)
}

/// The key as a submission (`{"student", "answers"}`): graded, it earns full marks.
pub fn key_json(student: &str, key: &[KeyProblem]) -> Value {
    let answers: Map<String, Value> = key
        .iter()
        .map(|k| {
            let leaves: Vec<(String, Value)> = k
                .fields
                .iter()
                .map(|(p, _, v)| (p.clone(), v.clone()))
                .collect();
            (k.id.clone(), nest(&leaves))
        })
        .collect();
    serde_json::json!({"student": student, "answers": answers})
}

fn points(x: f64) -> String {
    format_sig(x, 6)
}

/// "1 point", "2.5 points".
fn points_word(x: f64) -> String {
    if x == 1.0 {
        "1 point".into()
    } else {
        format!("{} points", points(x))
    }
}

/// A value as a reader wants it: a system's display, a number in 6 significant digits,
/// anything else as compact JSON.
pub fn show(v: &Value) -> String {
    if let Some(d) = v.get("display").and_then(Value::as_str) {
        return d.to_string();
    }
    match v {
        Value::Number(n) => n
            .as_f64()
            .map_or_else(|| n.to_string(), |x| format_sig(x, 6)),
        Value::Null => "null (infinite or undefined)".into(),
        other => text_of(other),
    }
}

fn vars_line(vars: &Map<String, Value>) -> String {
    vars.iter()
        .map(|(k, v)| format!("{k} = {}", text_of(v)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A Markdown table cell: pipes escaped, newlines as spaces.
fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace(['\n', '\r'], " ")
}

fn heading(p: &Problem, title: Option<&str>) -> String {
    match title {
        Some(t) => format!("{} — {t}", p.id),
        None => p.id.clone(),
    }
}

/// The sheet as Markdown.
pub fn sheet_md(a: &Assignment, s: &Sheet) -> String {
    let mut out = format!(
        "# {}\n\nStudent: {}\n\n",
        s.title.as_deref().unwrap_or(&s.assignment),
        s.student
    );
    for (p, sp) in a.problems.iter().zip(&s.problems) {
        let pts: f64 = sp.ask.iter().map(|f| f.points).sum();
        out.push_str(&format!(
            "## {} ({})\n\n",
            heading(p, sp.title.as_deref()),
            points_word(pts)
        ));
        if let Some(st) = &sp.statement {
            out.push_str(st);
            out.push_str("\n\n");
        }
        out.push_str("Answer (");
        out.push_str(&sp.op);
        out.push_str(" response fields):\n\n");
        for f in &sp.ask {
            out.push_str(&format!(
                "- `{}.{}` ({})\n",
                sp.id,
                dotted(&f.field),
                points_word(f.points)
            ));
        }
        out.push('\n');
    }
    out
}

/// `/info/overshoot` as `info.overshoot` (the CSV column after the problem id).
pub fn dotted(pointer: &str) -> String {
    pointer
        .split('/')
        .skip(1)
        .map(|t| t.replace("~1", "/").replace("~0", "~"))
        .collect::<Vec<_>>()
        .join(".")
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The sheet as a standalone HTML page.
pub fn sheet_html(a: &Assignment, s: &Sheet) -> String {
    let title = esc(s.title.as_deref().unwrap_or(&s.assignment));
    let mut out = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{title}</title>\n</head>\n<body>\n<h1>{title}</h1>\n<p>Student: {}</p>\n",
        esc(&s.student)
    );
    for (p, sp) in a.problems.iter().zip(&s.problems) {
        let pts: f64 = sp.ask.iter().map(|f| f.points).sum();
        out.push_str(&format!(
            "<section id=\"{}\">\n<h2>{} ({})</h2>\n",
            esc(&sp.id),
            esc(&heading(p, sp.title.as_deref())),
            points_word(pts)
        ));
        if let Some(st) = &sp.statement {
            out.push_str(&format!("<p>{}</p>\n", esc(st)));
        }
        out.push_str("<ul>\n");
        for f in &sp.ask {
            out.push_str(&format!(
                "<li><code>{}.{}</code> ({})</li>\n",
                esc(&sp.id),
                esc(&dotted(&f.field)),
                points_word(f.points)
            ));
        }
        out.push_str("</ul>\n</section>\n");
    }
    out.push_str("</body>\n</html>\n");
    out
}

/// The key as Markdown.
pub fn key_md(a: &Assignment, student: &str, key: &[KeyProblem]) -> String {
    let mut out = format!(
        "# Key: {}\n\nStudent: {student}\n\n",
        a.title.as_deref().unwrap_or(&a.id)
    );
    for (p, k) in a.problems.iter().zip(key) {
        out.push_str(&format!(
            "## {}\n\n",
            heading(p, p.title_for(&k.variables).as_deref())
        ));
        if !k.variables.is_empty() {
            out.push_str(&format!("Variables: {}\n\n", vars_line(&k.variables)));
        }
        out.push_str("| Field | Answer | Points |\n|---|---|---|\n");
        for (f, pts, v) in &k.fields {
            out.push_str(&format!(
                "| `{f}` | {} | {} |\n",
                cell(&show(v)),
                points(*pts)
            ));
        }
        out.push('\n');
    }
    out
}

/// The CSV gradebook: `student`, one column per problem (its points), `total`.
pub fn gradebook_csv(a: &Assignment, results: &[StudentResult]) -> String {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header = vec!["student".to_string()];
    header.extend(a.problems.iter().map(|p| p.id.clone()));
    header.push("total".into());
    let _ = w.write_record(&header);
    for r in results {
        let mut row = vec![r.student.clone()];
        for p in &a.problems {
            let s = r
                .problems
                .iter()
                .find(|x| x.id == p.id)
                .map_or(0.0, |x| x.score);
            row.push(points(s));
        }
        row.push(points(r.score));
        let _ = w.write_record(&row);
    }
    let bytes = w.into_inner().unwrap_or_default();
    String::from_utf8(bytes).unwrap_or_default()
}

/// A student's feedback page (Markdown): per problem the variables and, per asked field,
/// the points, the verdict and grade's message.
pub fn feedback_md(a: &Assignment, r: &StudentResult) -> String {
    let mut out = format!(
        "# {} — feedback for {}\n\n**Score: {} / {}**\n\n",
        a.title.as_deref().unwrap_or(&a.id),
        r.student,
        points(r.score),
        points(r.max_score)
    );
    if !r.submitted {
        out.push_str("No submission was received.\n\n");
    }
    for (p, pr) in a.problems.iter().zip(&r.problems) {
        out.push_str(&format!(
            "## {} ({} / {})\n\n",
            heading(p, p.title_for(&pr.variables).as_deref()),
            points(pr.score),
            points(pr.max_score)
        ));
        if !pr.variables.is_empty() {
            out.push_str(&format!("Your numbers: {}\n\n", vars_line(&pr.variables)));
        }
        if let Some(e) = &pr.error {
            out.push_str(&format!("Not graded: {}\n\n", e.message));
        }
        out.push_str("| Field | Points | Verdict | Feedback |\n|---|---|---|---|\n");
        for f in &pr.fields {
            out.push_str(&format!(
                "| `{}` | {} / {} | {} | {} |\n",
                f.grade.field,
                points(f.points),
                points(f.max_points),
                f.grade.verdict,
                cell(&f.grade.message)
            ));
        }
        out.push('\n');
    }
    if !r.unmatched.is_empty() {
        out.push_str("## Answers that were not graded\n\n");
        for u in &r.unmatched {
            out.push_str(&format!("- {}{}: {}\n", u.problem, u.field, u.message));
        }
        out.push('\n');
    }
    out
}
