//! `grade_student`: one student's whole assignment graded — the assignment (its JSON form,
//! docs/ASSIGNMENTS.md), the student id and their answers — with exactly the verdicts and
//! points of `POST /v1/assignments/grade` and `pulso assignment grade` (every answered field
//! through `grade`). It is the item a big class's job is made of (one per student, see
//! [`super::assignments::class_job`]), and a call of its own for an LMS that grades each
//! submission as it arrives.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value, json};

use super::Limits;
use super::assignments::{assignment, check_variables, student_id};
use super::operation::Operation;
use crate::assignment::{StudentResult, Submission, grade_missing, grade_student};
use crate::error::ApiError;

/// The `grade_student` body.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct GradeStudentRequest {
    /// The assignment (the JSON form of the assignment file).
    #[schema(value_type = crate::assignment::file::AssignmentFile)]
    pub assignment: Value,
    /// The student id (their variant is drawn from it and the assignment's seed).
    pub student: String,
    /// Problem id -> the answer: an object with fields of the problem's op response
    /// (nested as the response is: `{"info": {"overshoot": 16.3}}`).
    #[serde(default)]
    #[schema(value_type = BTreeMap<String, Object>)]
    pub answers: BTreeMap<String, Value>,
    /// False for a student of the roster who submitted nothing: every field then earns 0,
    /// "no submission", and `answers` must be empty (default true).
    #[serde(default = "submitted_default")]
    pub submitted: bool,
    /// Variables given instead of drawn: `{problem_id: {name: value}}`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<BTreeMap<String, BTreeMap<String, Object>>>)]
    pub variables: Option<Map<String, Value>>,
}

fn submitted_default() -> bool {
    true
}

/// The `grade_student` answer: the student's graded assignment, the object of
/// `pulso assignment grade --format json` and of `POST /v1/assignments/grade`'s `results`.
pub type GradeStudentResponse = StudentResult;

/// Validates and grades (see the module doc).
pub fn run(req: &GradeStudentRequest, limits: &Limits) -> Result<StudentResult, ApiError> {
    student_id(&req.student, "/student")?;
    let a = assignment(&req.assignment, limits)?;
    check_variables(&a, req.variables.as_ref())?;
    let vars = req.variables.as_ref();
    if !req.submitted {
        if let Some(pid) = req.answers.keys().next() {
            return Err(ApiError::invalid(
                format!("/answers/{}", crate::error::pointer_token(pid)),
                "a student who submitted nothing (submitted: false) has no answers; drop them or set submitted: true",
            ));
        }
        return Ok(grade_missing(&a, &req.student, vars, limits));
    }
    // the submission's own reader validates the answers (its pointers are this body's)
    let sub = Submission::from_json(&json!({"student": req.student, "answers": req.answers}))?;
    Ok(grade_student(&a, &sub, vars, limits))
}

/// `grade_student`.
pub struct GradeStudent;

impl Operation for GradeStudent {
    const NAME: &'static str = "grade_student";
    const SUMMARY: &'static str = "One student's assignment graded (every problem through grade, the points of the assignment): the item of a class graded as a job";
    type Request = GradeStudentRequest;
    type Response = StudentResult;

    fn run(req: &GradeStudentRequest, limits: &Limits) -> Result<StudentResult, ApiError> {
        run(req, limits)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::api::{Op, Request, decode_value, execute};

    fn hw() -> Value {
        json!({"id": "hw1", "seed": 7, "problem": [{
            "id": "q1", "op": "c2d",
            "params": {"system": "{K}/(s+1)", "ts": 0.1},
            "ask": {"system": 2},
            "variables": {"K": [2]}
        }]})
    }

    fn graded(body: Value) -> Result<StudentResult, ApiError> {
        let req = Request::from_value(Op::GradeStudent, body)?;
        match execute(&req, &Limits::default())? {
            crate::api::Response::GradeStudent(r) => Ok(r),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_right_answer_earns_the_points() {
        // ZOH of 2/(s+1), T = 0.1: 2(1 - e^-0.1)/(z - e^-0.1)
        let b = 2.0 * (1.0 - (-0.1f64).exp());
        let p = (-0.1f64).exp();
        let r = graded(json!({"assignment": hw(), "student": "ana",
            "answers": {"q1": {"system": format!("{b:.9}/(z-{p:.9})")}}}))
        .unwrap();
        assert_eq!((r.score, r.max_score, r.submitted), (2.0, 2.0, true));
        assert_eq!(r.problems[0].fields[0].points, 2.0);
        let wrong = graded(json!({"assignment": hw(), "student": "ana",
            "answers": {"q1": {"system": format!("{:.9}/(z-{p:.9})", b / 2.0)}}}))
        .unwrap();
        assert_eq!(wrong.score, 0.0);
        assert_eq!(wrong.problems[0].fields[0].grade.verdict, "incorrect");
    }

    #[test]
    fn a_missing_submission_is_zero_and_not_submitted() {
        let r = graded(json!({"assignment": hw(), "student": "bo", "submitted": false})).unwrap();
        assert_eq!((r.score, r.max_score, r.submitted), (0.0, 2.0, false));
        let e = graded(
            json!({"assignment": hw(), "student": "bo", "submitted": false,
            "answers": {"q1": {"system": "1/(z-1)"}}}),
        )
        .unwrap_err();
        assert_eq!(e.field.as_deref(), Some("/answers/q1"));
    }

    #[test]
    fn bad_inputs_name_their_field() {
        for (body, at) in [
            (json!({"assignment": hw(), "student": " "}), "/student"),
            (
                json!({"assignment": {"id": "x", "problem": []}, "student": "a"}),
                "/assignment/problem",
            ),
            (
                json!({"assignment": hw(), "student": "a", "answers": {"q1": 3}}),
                "/answers/q1",
            ),
            (
                json!({"assignment": hw(), "student": "a", "variables": {"q9": {"K": 1}}}),
                "/variables/q9",
            ),
        ] {
            let e = graded(body.clone()).unwrap_err();
            assert_eq!(e.field.as_deref(), Some(at), "{body}: {}", e.message);
        }
        let unknown: Result<GradeStudentRequest, _> =
            decode_value(json!({"assignment": hw(), "student": "a", "extra": 1}));
        assert_eq!(unknown.unwrap_err().field.as_deref(), Some("/extra"));
    }
}
