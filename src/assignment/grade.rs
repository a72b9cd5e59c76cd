//! A student's problems graded through the `grade` operation ([`crate::api::grade`]) — one
//! comparison, one set of verdicts — and a whole class graded in parallel (rayon, each
//! item through [`crate::api::execute`] under its own work budget, as the batch engine
//! runs its items).
//!
//! For each problem: the student's variables (drawn, or given by a platform), the asked
//! fields the student answered, and one `grade` request with them. An asked field with no
//! answer is graded with the key's value in its place (so its verdict object has grade's
//! reference and tolerance) and then marked `incorrect`, "no answer", 0 points. A field
//! earns its `ask` points when its verdict is `correct`. Answers that match no asked field
//! (an unknown problem, an unasked field) are listed in `unmatched`, never dropped
//! silently.

use std::collections::{BTreeMap, HashMap};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use super::submission::{Roster, Submission, unasked};
use super::validate::{nest, reference};
use super::{Assignment, Problem};
use crate::api::compare::ToleranceOut;
use crate::api::grade::{FieldGrade, GradeResponse};
use crate::api::{Limits, Request, Response, execute};
use crate::error::{ApiError, ErrorBody, ErrorKind};

/// One asked field's verdict: grade's field object plus its points.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct FieldResult {
    /// grade's verdict on the field.
    #[serde(flatten)]
    pub grade: FieldGrade,
    /// Points earned: `max_points` when the verdict is `correct`, else 0.
    pub points: f64,
    /// The field's points in the assignment's `ask`.
    pub max_points: f64,
}

/// One problem of a student's result.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct ProblemResult {
    /// The problem's id.
    pub id: String,
    /// Points earned.
    pub score: f64,
    /// Points possible.
    pub max_score: f64,
    /// One verdict per asked field, in pointer order.
    pub fields: Vec<FieldResult>,
    /// The student's variables (name -> value).
    #[schema(value_type = Object)]
    pub variables: Map<String, Value>,
    /// Why the problem could not be graded (its variant does not compute, the work
    /// budget), when it could not; every field then earns 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<ErrorBody>,
}

/// An answer that matches no asked field.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct Unmatched {
    /// The problem id as submitted.
    pub problem: String,
    /// The answer's JSON pointer within that problem's answer ("" for the whole problem).
    pub field: String,
    /// Why it was not graded.
    pub message: String,
}

/// A student's graded assignment (`pulso assignment grade --format json`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct StudentResult {
    /// The student id.
    pub student: String,
    /// The assignment's id.
    pub assignment: String,
    /// Points earned.
    pub score: f64,
    /// Points possible.
    pub max_score: f64,
    /// One result per problem, in the assignment's order.
    pub problems: Vec<ProblemResult>,
    /// False for a student of the roster without a submission (every field "no submission").
    pub submitted: bool,
    /// Answers that match no asked field (reported, not graded).
    pub unmatched: Vec<Unmatched>,
}

/// A class's results.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ClassResult {
    /// One per student: the roster's order, then the submissions not in it.
    pub results: Vec<StudentResult>,
    /// What the teacher should know (a submission of a student not in the roster).
    pub warnings: Vec<String>,
}

/// One (student, problem) to grade.
struct Task {
    student: usize,
    problem: usize,
    vars: Map<String, Value>,
    /// Per ask (in the problem's order): the student's answer, if any.
    answers: Vec<Option<Value>>,
    /// The error of the variables (a bad override), when they could not be had.
    error: Option<ApiError>,
}

struct Planned {
    student: String,
    submitted: bool,
    unmatched: Vec<Unmatched>,
}

fn plan(
    a: &Assignment,
    who: usize,
    student: &str,
    sub: Option<&Submission>,
    overrides: Option<&Map<String, Value>>,
    tasks: &mut Vec<Task>,
) -> Planned {
    let mut unmatched = Vec::new();
    if let Some(s) = sub {
        for (pid, ans) in &s.answers {
            let Some(p) = a.problem(pid) else {
                let ids: Vec<&str> = a.problems.iter().map(|p| p.id.as_str()).collect();
                unmatched.push(Unmatched {
                    problem: pid.clone(),
                    field: String::new(),
                    message: format!(
                        "the assignment has no problem '{pid}'; its problems: {}",
                        ids.join(", ")
                    ),
                });
                continue;
            };
            if !ans.is_object() {
                unmatched.push(Unmatched {
                    problem: pid.clone(),
                    field: String::new(),
                    message: format!(
                        "a problem's answer is an object with fields of the {} response, got {}",
                        p.op.name(),
                        ans
                    ),
                });
                continue;
            }
            let asked: Vec<&str> = p.ask.iter().map(|x| x.pointer.as_str()).collect();
            let mut extra = Vec::new();
            unasked(ans, &asked, "", &mut extra);
            for f in extra {
                unmatched.push(Unmatched {
                    problem: pid.clone(),
                    field: f.clone(),
                    message: format!(
                        "{f} is not an asked field of {pid}; asked: {}",
                        asked.join(", ")
                    ),
                });
            }
        }
    }
    for (pi, p) in a.problems.iter().enumerate() {
        let given = sub
            .and_then(|s| s.answers.get(&p.id))
            .filter(|v| v.is_object());
        let answers = p
            .ask
            .iter()
            .map(|x| given.and_then(|g| g.pointer(&x.pointer)).cloned())
            .collect();
        let (vars, error) = match a.variables_with(student, p, overrides) {
            Ok(v) => (v, None),
            Err(e) => (Map::new(), Some(e.under("/variables"))),
        };
        tasks.push(Task {
            student: who,
            problem: pi,
            vars,
            answers,
            error,
        });
    }
    Planned {
        student: student.to_string(),
        submitted: sub.is_some(),
        unmatched,
    }
}

type RefKey = (usize, String);

fn ref_key(problem: usize, vars: &Map<String, Value>) -> RefKey {
    (problem, Value::Object(vars.clone()).to_string())
}

/// The references the tasks need (those with an unanswered field), each computed once.
fn references(
    a: &Assignment,
    tasks: &[Task],
    limits: &Limits,
) -> HashMap<RefKey, Result<Value, ApiError>> {
    let mut need: BTreeMap<RefKey, (usize, &Map<String, Value>)> = BTreeMap::new();
    for t in tasks {
        if t.error.is_none() && t.answers.iter().any(Option::is_none) {
            need.entry(ref_key(t.problem, &t.vars))
                .or_insert((t.problem, &t.vars));
        }
    }
    let need: Vec<_> = need.into_iter().collect();
    need.into_par_iter()
        .map(|(k, (pi, vars))| (k, reference(&a.problems[pi], vars, limits)))
        .collect()
}

fn not_graded(p: &Problem, vars: Map<String, Value>, e: &ApiError) -> ProblemResult {
    let fields = p
        .ask
        .iter()
        .map(|x| FieldResult {
            grade: FieldGrade {
                field: x.pointer.clone(),
                correct: false,
                verdict: "incorrect".into(),
                message: format!("not graded: {}", e.message),
                reference: Value::Null,
                tolerance: ToleranceOut::default(),
                relative_error: None,
                comparison: None,
                error: Some(e.body()),
            },
            points: 0.0,
            max_points: x.points,
        })
        .collect();
    ProblemResult {
        id: p.id.clone(),
        score: 0.0,
        max_score: p.max_score(),
        fields,
        variables: vars,
        error: Some(e.body()),
    }
}

fn grade_task(
    a: &Assignment,
    t: Task,
    submitted: bool,
    refs: &HashMap<RefKey, Result<Value, ApiError>>,
    limits: &Limits,
) -> ProblemResult {
    let p = &a.problems[t.problem];
    if let Some(e) = &t.error {
        return not_graded(p, t.vars, e);
    }
    let key = if t.answers.iter().any(Option::is_none) {
        match refs.get(&ref_key(t.problem, &t.vars)) {
            Some(Ok(r)) => Some(r),
            Some(Err(e)) => return not_graded(p, t.vars, e),
            None => {
                let e = ApiError::new(ErrorKind::Internal, "the problem's reference is missing");
                return not_graded(p, t.vars, &e);
            }
        }
    } else {
        None
    };
    let mut leaves = Vec::with_capacity(p.ask.len());
    for (x, ans) in p.ask.iter().zip(&t.answers) {
        let v = match ans {
            Some(v) => Some(v.clone()),
            None => key.and_then(|k| k.pointer(&x.pointer)).cloned(),
        };
        if let Some(v) = v {
            leaves.push((x.pointer.clone(), v));
        }
    }
    let graded: Result<GradeResponse, ApiError> = p
        .grade_request(&t.vars, nest(&leaves))
        .and_then(|req| execute(&Request::Grade(Box::new(req)), limits))
        .and_then(|r| match r {
            Response::Grade(g) => Ok(g),
            _ => Err(ApiError::new(
                ErrorKind::Internal,
                "grade answered another operation",
            )),
        });
    let graded = match graded {
        Ok(g) => g,
        Err(e) => return not_graded(p, t.vars, &e),
    };
    let mut by_field: HashMap<String, FieldGrade> = graded
        .fields
        .into_iter()
        .map(|f| (f.field.clone(), f))
        .collect();
    let absent = if submitted {
        "no answer"
    } else {
        "no submission"
    };
    let mut score = 0.0;
    let fields = p
        .ask
        .iter()
        .zip(&t.answers)
        .map(|(x, ans)| {
            let mut g = by_field.remove(&x.pointer).unwrap_or_else(|| FieldGrade {
                field: x.pointer.clone(),
                correct: false,
                verdict: "incorrect".into(),
                message: "the reference has no such field for this variant".into(),
                reference: Value::Null,
                tolerance: ToleranceOut::default(),
                relative_error: None,
                comparison: None,
                error: None,
            });
            if ans.is_none() {
                g.correct = false;
                g.verdict = "incorrect".into();
                g.message = absent.into();
                g.relative_error = None;
                g.comparison = None;
                g.error = None;
            }
            let points = if g.correct { x.points } else { 0.0 };
            score += points;
            FieldResult {
                grade: g,
                points,
                max_points: x.points,
            }
        })
        .collect();
    ProblemResult {
        id: p.id.clone(),
        score,
        max_score: p.max_score(),
        fields,
        variables: t.vars,
        error: None,
    }
}

fn run(
    a: &Assignment,
    planned: Vec<Planned>,
    tasks: Vec<Task>,
    limits: &Limits,
) -> Vec<StudentResult> {
    let refs = references(a, &tasks, limits);
    let submitted: Vec<bool> = planned.iter().map(|p| p.submitted).collect();
    let graded: Vec<(usize, ProblemResult)> = tasks
        .into_par_iter()
        .map(|t| {
            let who = t.student;
            (who, grade_task(a, t, submitted[who], &refs, limits))
        })
        .collect();
    let mut out: Vec<StudentResult> = planned
        .into_iter()
        .map(|p| StudentResult {
            student: p.student,
            assignment: a.id.clone(),
            score: 0.0,
            max_score: a.max_score(),
            problems: Vec::with_capacity(a.problems.len()),
            submitted: p.submitted,
            unmatched: p.unmatched,
        })
        .collect();
    for (who, r) in graded {
        out[who].score += r.score;
        out[who].problems.push(r);
    }
    out
}

/// Grades one student's submission. `overrides` gives variables instead of the draw
/// (`{problem_id: {name: value}}`, e.g. PrairieLearn's `params`); a bad override makes that
/// problem ungraded with the error (pointer `/variables/q1/K`), never a panic.
pub fn grade_student(
    a: &Assignment,
    s: &Submission,
    overrides: Option<&Map<String, Value>>,
    limits: &Limits,
) -> StudentResult {
    grade_one(a, &s.student, Some(s), overrides, limits)
}

/// Grades a roster's student who submitted nothing: every field 0, "no submission"
/// (`submitted` false), as [`grade_class`] does for them.
pub fn grade_missing(
    a: &Assignment,
    student: &str,
    overrides: Option<&Map<String, Value>>,
    limits: &Limits,
) -> StudentResult {
    grade_one(a, student, None, overrides, limits)
}

fn grade_one(
    a: &Assignment,
    student: &str,
    sub: Option<&Submission>,
    overrides: Option<&Map<String, Value>>,
    limits: &Limits,
) -> StudentResult {
    let mut tasks = Vec::new();
    let planned = vec![plan(a, 0, student, sub, overrides, &mut tasks)];
    let mut out = run(a, planned, tasks, limits);
    out.pop().unwrap_or_else(|| StudentResult {
        student: student.to_string(),
        assignment: a.id.clone(),
        score: 0.0,
        max_score: a.max_score(),
        problems: Vec::new(),
        submitted: sub.is_some(),
        unmatched: Vec::new(),
    })
}

/// The students of a class, in grading order, each with their submission (None: a roster
/// student who submitted nothing), and the warnings for the teacher.
pub struct ClassOrder<'a> {
    /// The roster's order, then the submissions not in it (or the submissions' order).
    pub students: Vec<(String, Option<&'a Submission>)>,
    /// A submission of a student not in the roster (graded anyway).
    pub warnings: Vec<String>,
}

/// Orders a class for grading: with a roster every student of it (with their submission
/// or none), then the submissions of students not in it (each named in a warning); without
/// one the submissions in their order. Refused: two submissions of one student, more than
/// `max_students` students. [`grade_class`] and a class graded as a job both use it, so
/// both grade the same students in the same order.
pub fn class_order<'a>(
    subs: &'a [Submission],
    roster: Option<&Roster>,
    limits: &Limits,
) -> Result<ClassOrder<'a>, ApiError> {
    let mut by_student: HashMap<&str, usize> = HashMap::new();
    for (i, s) in subs.iter().enumerate() {
        if let Some(j) = by_student.insert(s.student.as_str(), i) {
            let src = |k: usize| {
                subs[k]
                    .source
                    .clone()
                    .unwrap_or_else(|| format!("submission {}", k + 1))
            };
            return Err(ApiError::invalid(
                format!("/submissions/{i}/student"),
                format!(
                    "student '{}' has two submissions ({} and {}); give one",
                    s.student,
                    src(j),
                    src(i)
                ),
            ));
        }
    }
    let mut order: Vec<(String, Option<&Submission>)> = Vec::new();
    let mut warnings = Vec::new();
    match roster {
        Some(r) => {
            for st in &r.students {
                order.push((st.clone(), by_student.get(st.as_str()).map(|&i| &subs[i])));
            }
            let listed: std::collections::HashSet<&str> =
                r.students.iter().map(String::as_str).collect();
            for s in subs {
                if !listed.contains(s.student.as_str()) {
                    warnings.push(format!(
                        "{}: student '{}' is not in the roster (graded anyway)",
                        s.source.as_deref().unwrap_or("submission"),
                        s.student
                    ));
                    order.push((s.student.clone(), Some(s)));
                }
            }
        }
        None => order.extend(subs.iter().map(|s| (s.student.clone(), Some(s)))),
    }
    if order.len() > limits.max_students {
        return Err(ApiError::new(
            ErrorKind::PayloadTooLarge,
            format!(
                "{} students; at most {} are accepted (max_students)",
                order.len(),
                limits.max_students
            ),
        )
        .with_field("/submissions"));
    }
    Ok(ClassOrder {
        students: order,
        warnings,
    })
}

/// Grades a class: every submission, and with a roster every student of it (those without
/// a submission get 0, "no submission"; submissions of students not in it are graded and
/// reported in `warnings`). Refused as [`class_order`] refuses.
pub fn grade_class(
    a: &Assignment,
    subs: &[Submission],
    roster: Option<&Roster>,
    overrides: Option<&Map<String, Value>>,
    limits: &Limits,
) -> Result<ClassResult, ApiError> {
    let ClassOrder {
        students: order,
        warnings,
    } = class_order(subs, roster, limits)?;
    let mut tasks = Vec::with_capacity(order.len() * a.problems.len());
    let planned: Vec<Planned> = order
        .iter()
        .enumerate()
        .map(|(i, (st, sub))| plan(a, i, st, *sub, overrides, &mut tasks))
        .collect();
    Ok(ClassResult {
        results: run(a, planned, tasks, limits),
        warnings,
    })
}
