//! Assignments: a problem set with numbers of its own for every student, its answer key,
//! and a class's submissions graded with points and feedback — built on the `grade`
//! operation ([`crate::api::grade`]), never beside it: one comparison, one set of verdicts.
//! The file format, the draw of the variants and the CLI are documented in
//! docs/ASSIGNMENTS.md.
//!
//! * [`file`]: the schema (TOML or JSON) and line-aware errors;
//! * [`variant`]: the stable draw of a student's variant;
//! * [`substitute`]: `{name}` replacement;
//! * [`validate`]: everything checked before anything is graded;
//! * [`submission`]: JSON/TOML submissions, a class CSV, a roster;
//! * [`grade`]: a student's and a class's problems graded through `grade`;
//! * [`render`]: sheets, keys, the CSV gradebook and the Markdown feedback;
//! * [`platform`]: Gradescope and PrairieLearn (docs/PLATFORMS.md).
//!
//! ```no_run
//! use pulso::api::Limits;
//! use pulso::assignment::{Assignment, Submission, grade_student};
//! let limits = Limits::default();
//! let a = Assignment::from_path("tarea3.toml".as_ref(), &limits).unwrap();
//! let s = Submission::from_path("ana.json".as_ref()).unwrap();
//! let result = grade_student(&a, &s, None, &limits);
//! println!("{} / {}", result.score, result.max_score);
//! ```

pub mod cli;
pub mod file;
pub mod grade;
pub mod platform;
pub mod render;
pub mod submission;
pub mod substitute;
pub mod validate;
pub mod variant;

use std::path::Path;

use serde_json::{Map, Value};

use crate::api::Limits;
use crate::api::Op;
use crate::api::grade::{GradeRequest, GradeTolerance};
use crate::error::ApiError;

pub use file::{AssignmentFile, FileError};
pub use grade::{
    ClassOrder, ClassResult, FieldResult, ProblemResult, StudentResult, Unmatched, class_order,
    grade_class, grade_missing, grade_student,
};
pub use submission::{Roster, Submission};
pub use variant::Variable;

/// An asked field of a problem.
#[derive(Clone, Debug, PartialEq)]
pub struct Ask {
    /// The key as written (`system`, `/info/overshoot`).
    pub key: String,
    /// Its JSON pointer into the op's response (`/system`).
    pub pointer: String,
    /// Points it earns when its verdict is `correct`.
    pub points: f64,
}

/// A validated problem.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    /// The problem's id.
    pub id: String,
    /// Its title.
    pub title: Option<String>,
    /// Its statement (with `{name}`s).
    pub statement: Option<String>,
    /// The operation.
    pub op: Op,
    /// The operation's request (with `{name}`s).
    pub params: Value,
    /// The asked fields, sorted by pointer.
    pub ask: Vec<Ask>,
    /// The variables, sorted by name.
    pub variables: Vec<Variable>,
    /// grade's options: the defaults' with this problem's on top.
    pub tolerance: Option<GradeTolerance>,
    /// grade's `cancel`.
    pub cancel: Option<bool>,
    /// grade's `cancel_tolerance`.
    pub cancel_tolerance: Option<f64>,
    /// grade's `up_to_gain`.
    pub up_to_gain: Option<bool>,
}

impl Problem {
    /// The sum of the asked fields' points.
    pub fn max_score(&self) -> f64 {
        self.ask.iter().map(|a| a.points).sum()
    }

    /// The params of a variant (every `{name}` replaced).
    pub fn params_for(&self, vars: &Map<String, Value>) -> Result<Value, ApiError> {
        substitute::value(&self.params, vars, "/params")
    }

    /// The statement of a variant.
    pub fn statement_for(&self, vars: &Map<String, Value>) -> Option<String> {
        self.statement.as_ref().map(|s| {
            substitute::string(s, vars, "/statement")
                .map_or_else(|_| s.clone(), |v| substitute::text_of(&v))
        })
    }

    /// The title of a variant.
    pub fn title_for(&self, vars: &Map<String, Value>) -> Option<String> {
        self.title.as_ref().map(|s| {
            substitute::string(s, vars, "/title")
                .map_or_else(|_| s.clone(), |v| substitute::text_of(&v))
        })
    }

    /// The grade request of a variant's `answer`.
    pub fn grade_request(
        &self,
        vars: &Map<String, Value>,
        answer: Value,
    ) -> Result<GradeRequest, ApiError> {
        Ok(GradeRequest {
            op: self.op.name().to_string(),
            params: self.params_for(vars)?,
            answer,
            tolerance: self.tolerance.clone(),
            cancel: self.cancel,
            cancel_tolerance: self.cancel_tolerance,
            up_to_gain: self.up_to_gain,
        })
    }
}

/// A validated assignment.
#[derive(Clone, Debug, PartialEq)]
pub struct Assignment {
    /// Its id.
    pub id: String,
    /// Its title.
    pub title: Option<String>,
    /// The seed of the variants.
    pub seed: u64,
    /// The problems, in order.
    pub problems: Vec<Problem>,
}

impl Assignment {
    /// Reads and validates an assignment file (`.toml`, else JSON); errors name the file,
    /// the line (TOML) and the JSON pointer.
    pub fn from_path(path: &Path, limits: &Limits) -> Result<Assignment, FileError> {
        let (v, lines) = file::read_path(path)?;
        validate::assignment(&v, limits).map_err(|e| lines.error(e))
    }

    /// Reads and validates TOML text; `name` names it in errors.
    pub fn from_toml_str(text: &str, name: &str, limits: &Limits) -> Result<Assignment, FileError> {
        let (v, lines) = file::toml_to_json(text, Some(name))?;
        validate::assignment(&v, limits).map_err(|e| lines.error(e))
    }

    /// Validates the JSON form (errors carry JSON pointers).
    pub fn from_json(v: &Value, limits: &Limits) -> Result<Assignment, ApiError> {
        validate::assignment(v, limits)
    }

    /// The problem `id`.
    pub fn problem(&self, id: &str) -> Option<&Problem> {
        self.problems.iter().find(|p| p.id == id)
    }

    /// The drawn variables (name -> value) of `student` for problem `problem_id` (see
    /// [`variant`] for the function); None for an unknown problem.
    pub fn variables_for(&self, student: &str, problem_id: &str) -> Option<Map<String, Value>> {
        let p = self.problem(problem_id)?;
        Some(variant::draw(&p.variables, self.seed, student, &p.id))
    }

    /// A student's variables for problem `p`: `overrides` (a platform's own draw, e.g.
    /// PrairieLearn's `params`: `{problem_id: {name: value}}`) where given, drawn otherwise.
    /// Errors name the override by its pointer (`/q1/K`).
    pub fn variables_with(
        &self,
        student: &str,
        p: &Problem,
        overrides: Option<&Map<String, Value>>,
    ) -> Result<Map<String, Value>, ApiError> {
        let mut vars = variant::draw(&p.variables, self.seed, student, &p.id);
        let Some(o) = overrides.and_then(|o| o.get(&p.id)) else {
            return Ok(vars);
        };
        let ptr = format!("/{}", crate::error::pointer_token(&p.id));
        let Value::Object(o) = o else {
            return Err(ApiError::invalid(
                ptr,
                "a problem's variables are an object {name: value}",
            ));
        };
        for (k, v) in o {
            let at = format!("{ptr}/{}", crate::error::pointer_token(k));
            if !vars.contains_key(k) {
                let known: Vec<&str> = p.variables.iter().map(|v| v.name.as_str()).collect();
                return Err(ApiError::invalid(
                    at,
                    format!(
                        "problem {} has no variable '{k}'; its variables: {}",
                        p.id,
                        if known.is_empty() {
                            "none".into()
                        } else {
                            known.join(", ")
                        }
                    ),
                ));
            }
            if !(v.is_number() || v.is_string()) {
                return Err(ApiError::invalid(
                    at,
                    "a variable's value is a number or a string",
                ));
            }
            vars.insert(k.clone(), v.clone());
        }
        Ok(vars)
    }

    /// The sum of every problem's points.
    pub fn max_score(&self) -> f64 {
        self.problems.iter().map(Problem::max_score).sum()
    }
}
