//! The transport-neutral requests of the assignment routes (`POST /v1/assignments/grade`,
//! `/sheet`, `/key`): stateless — the assignment travels in every request in its JSON form
//! (docs/ASSIGNMENTS.md) — validated with JSON pointers into the body
//! (`/assignment/problem/0/op`, `/submissions/3/answers/q1`, `/variables/q2/K`), and
//! computed by [`crate::assignment`], which grades every answer through `grade`.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use super::Limits;
use crate::assignment::render::{self, Sheet};
use crate::assignment::{Assignment, Roster, StudentResult, Submission, class_order, grade_class};
use crate::error::{ApiError, ErrorKind, pointer_token};

/// A submission in its JSON form.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SubmissionFile {
    /// The student id (the one the sheets were made for).
    pub student: String,
    /// Problem id -> its answer: an object with fields of the problem's op response
    /// (nested as the response is: `{"info": {"overshoot": 16.3}}`).
    #[serde(default)]
    #[schema(value_type = BTreeMap<String, Object>)]
    pub answers: BTreeMap<String, Value>,
}

/// `POST /v1/assignments/grade` body.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct AssignmentGradeRequest {
    /// The assignment (the JSON form of the assignment file).
    #[schema(value_type = crate::assignment::file::AssignmentFile)]
    pub assignment: Value,
    /// One submission per student.
    #[schema(value_type = Vec<SubmissionFile>)]
    pub submissions: Vec<Value>,
    /// The class's student ids: those without a submission get 0, "no submission";
    /// submissions of others are graded and named in `warnings`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roster: Option<Vec<String>>,
    /// Variables given instead of drawn, for every student: `{problem_id: {name: value}}`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<BTreeMap<String, BTreeMap<String, Object>>>)]
    pub variables: Option<Map<String, Value>>,
}

/// `POST /v1/assignments/grade` answer.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct AssignmentGradeResponse {
    /// One object per student (as `pulso assignment grade --format json`): the roster's
    /// order, then the submissions not in it.
    pub results: Vec<StudentResult>,
    /// What the teacher should know (a submission of a student not in the roster).
    pub warnings: Vec<String>,
}

/// `POST /v1/assignments/sheet` and `/key` body.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct AssignmentStudentRequest {
    /// The assignment (the JSON form of the assignment file).
    #[schema(value_type = crate::assignment::file::AssignmentFile)]
    pub assignment: Value,
    /// The student id.
    pub student: String,
    /// Variables given instead of drawn: `{problem_id: {name: value}}`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<BTreeMap<String, BTreeMap<String, Object>>>)]
    pub variables: Option<Map<String, Value>>,
}

/// `POST /v1/assignments/key` answer: a submission that earns full marks.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct AssignmentKeyResponse {
    /// The student id.
    pub student: String,
    /// Problem id -> the reference answer of every asked field.
    #[schema(value_type = BTreeMap<String, Object>)]
    pub answers: Map<String, Value>,
}

pub(crate) fn assignment(v: &Value, limits: &Limits) -> Result<Assignment, ApiError> {
    Assignment::from_json(v, limits).map_err(|e| e.under("/assignment"))
}

/// Every override names a problem and its variables, with a number or a string.
pub(crate) fn check_variables(
    a: &Assignment,
    vars: Option<&Map<String, Value>>,
) -> Result<(), ApiError> {
    let Some(vars) = vars else { return Ok(()) };
    for (pid, v) in vars {
        let at = format!("/variables/{}", pointer_token(pid));
        let Some(p) = a.problem(pid) else {
            let ids: Vec<&str> = a.problems.iter().map(|p| p.id.as_str()).collect();
            return Err(ApiError::invalid(
                at,
                format!(
                    "the assignment has no problem '{pid}'; its problems: {}",
                    ids.join(", ")
                ),
            ));
        };
        let mut one = Map::new();
        one.insert(pid.clone(), v.clone());
        a.variables_with("", p, Some(&one))
            .map_err(|e| e.under("/variables"))?;
    }
    Ok(())
}

pub(crate) fn student_id(s: &str, ptr: &str) -> Result<(), ApiError> {
    if s.trim().is_empty() {
        return Err(ApiError::invalid(ptr, "the student id is non-empty"));
    }
    Ok(())
}

/// A class's request, validated: the assignment, the submissions, the roster.
struct Class {
    assignment: Assignment,
    submissions: Vec<Submission>,
    roster: Option<Roster>,
}

fn class(req: &AssignmentGradeRequest, limits: &Limits) -> Result<Class, ApiError> {
    if req.submissions.len() > limits.max_students {
        return Err(too_many(req.submissions.len(), limits));
    }
    let a = assignment(&req.assignment, limits)?;
    check_variables(&a, req.variables.as_ref())?;
    let submissions = req
        .submissions
        .iter()
        .enumerate()
        .map(|(i, s)| Submission::from_json(s).map_err(|e| e.under(&format!("/submissions/{i}"))))
        .collect::<Result<Vec<_>, _>>()?;
    let roster = match &req.roster {
        None => None,
        Some(list) => {
            let mut seen = std::collections::HashSet::new();
            for (i, s) in list.iter().enumerate() {
                student_id(s, &format!("/roster/{i}"))?;
                if !seen.insert(s.as_str()) {
                    return Err(ApiError::invalid(
                        format!("/roster/{i}"),
                        format!("student '{s}' is listed twice"),
                    ));
                }
            }
            Some(Roster {
                students: list.clone(),
            })
        }
    };
    Ok(Class {
        assignment: a,
        submissions,
        roster,
    })
}

/// Grades a class.
pub fn grade(
    req: &AssignmentGradeRequest,
    limits: &Limits,
) -> Result<AssignmentGradeResponse, ApiError> {
    let c = class(req, limits)?;
    let graded = grade_class(
        &c.assignment,
        &c.submissions,
        c.roster.as_ref(),
        req.variables.as_ref(),
        limits,
    )?;
    Ok(AssignmentGradeResponse {
        results: graded.results,
        warnings: graded.warnings,
    })
}

/// How many students a class request names (submissions plus roster students), before it
/// is validated: the size that decides between grading it at once and as a job.
pub fn class_size(req: &AssignmentGradeRequest) -> usize {
    match &req.roster {
        None => req.submissions.len(),
        Some(roster) => {
            let listed: std::collections::HashSet<&str> =
                roster.iter().map(String::as_str).collect();
            let extra = req
                .submissions
                .iter()
                .filter(|s| {
                    s.get("student")
                        .and_then(Value::as_str)
                        .is_none_or(|st| !listed.contains(st))
                })
                .count();
            roster.len() + extra
        }
    }
}

/// A class as the items of a job: one `grade_student` batch item per student, in the
/// order of [`grade`]'s `results` (id: the student id), and the warnings [`grade`] would
/// give. Validated as [`grade`] validates, so a class that is refused at once is refused
/// here with the same error, and every item's result is the object [`grade`] returns for
/// that student.
pub struct ClassJob {
    /// The NDJSON item lines.
    pub items: Vec<Vec<u8>>,
    /// What the teacher should know (a submission of a student not in the roster).
    pub warnings: Vec<String>,
}

/// See [`ClassJob`].
pub fn class_job(req: &AssignmentGradeRequest, limits: &Limits) -> Result<ClassJob, ApiError> {
    let c = class(req, limits)?;
    let order = class_order(&c.submissions, c.roster.as_ref(), limits)?;
    let op = <super::grade_student::GradeStudent as super::Operation>::NAME;
    let items = order
        .students
        .iter()
        .map(|(student, sub)| {
            let mut params = Map::new();
            params.insert("assignment".into(), req.assignment.clone());
            params.insert("student".into(), Value::String(student.clone()));
            match sub {
                Some(s) => {
                    let answers: Map<String, Value> = s
                        .answers
                        .iter()
                        .map(|(k, v)| (k.clone(), v.clone()))
                        .collect();
                    params.insert("answers".into(), Value::Object(answers));
                }
                None => {
                    params.insert("submitted".into(), Value::Bool(false));
                }
            }
            if let Some(v) = &req.variables {
                params.insert("variables".into(), Value::Object(v.clone()));
            }
            let item = serde_json::json!({"id": student, "op": op, "params": params});
            serde_json::to_vec(&item).unwrap_or_default()
        })
        .collect();
    Ok(ClassJob {
        items,
        warnings: order.warnings,
    })
}

fn too_many(students: usize, limits: &Limits) -> ApiError {
    ApiError::new(
        ErrorKind::PayloadTooLarge,
        format!(
            "{students} students; at most {} are accepted (max_students)",
            limits.max_students
        ),
    )
    .with_field("/submissions")
}

/// A student's sheet.
pub fn sheet(req: &AssignmentStudentRequest, limits: &Limits) -> Result<Sheet, ApiError> {
    student_id(&req.student, "/student")?;
    let a = assignment(&req.assignment, limits)?;
    check_variables(&a, req.variables.as_ref())?;
    render::sheet(&a, &req.student, req.variables.as_ref()).map_err(|e| e.under("/variables"))
}

/// A student's key.
pub fn key(
    req: &AssignmentStudentRequest,
    limits: &Limits,
) -> Result<AssignmentKeyResponse, ApiError> {
    student_id(&req.student, "/student")?;
    let a = assignment(&req.assignment, limits)?;
    check_variables(&a, req.variables.as_ref())?;
    let k = render::key(&a, &req.student, req.variables.as_ref(), limits)
        .map_err(|e| e.under("/assignment"))?;
    let v = render::key_json(&req.student, &k);
    Ok(AssignmentKeyResponse {
        student: req.student.clone(),
        answers: v
            .get("answers")
            .and_then(Value::as_object)
            .cloned()
            .unwrap_or_default(),
    })
}
