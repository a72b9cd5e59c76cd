//! `pulso assignment check | sheet | key | grade`: thin commands over the library (the
//! platform modes `gradescope` and `prairielearn` are variants of the same enum). Exit
//! codes: 0 done, 2 the input was refused (the message names the file, line or pointer),
//! 1 an output could not be written.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Subcommand, ValueEnum};
use serde_json::{Map, Value};

use super::file::{self, FileError};
use super::render;
use super::{Assignment, Roster, StudentResult, Submission, grade_class, validate};
use crate::config::LimitArgs;

/// Output format of `sheet`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SheetFormat {
    /// Markdown.
    Md,
    /// A standalone HTML page.
    Html,
    /// JSON (for programs).
    Json,
}

/// Output format of `key`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeyFormat {
    /// Markdown.
    Md,
    /// JSON: a submission `{"student", "answers"}` (it grades full marks).
    Json,
}

/// Output format of `grade`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum GradeFormat {
    /// A JSON array: one result object per student.
    Json,
    /// The gradebook: student, one column per problem, total.
    Csv,
    /// The feedback pages, one per student.
    Md,
}

/// Output format of `check`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum CheckFormat {
    /// A line per problem.
    Text,
    /// JSON.
    Json,
}

/// The `pulso assignment` subcommands.
#[derive(Subcommand, Debug)]
pub enum AssignmentCommand {
    /// Validate an assignment file; print each problem's variants and points.
    Check {
        /// The assignment file (.toml, or JSON).
        assignment: PathBuf,
        /// Output format.
        #[arg(long, value_enum, default_value_t = CheckFormat::Text)]
        format: CheckFormat,
        /// Request limits.
        #[command(flatten)]
        limits: LimitArgs,
    },
    /// A student's problem sheet: the statements with their numbers.
    Sheet {
        /// The assignment file (.toml, or JSON).
        assignment: PathBuf,
        /// The student id.
        #[arg(long)]
        student: String,
        /// Output format.
        #[arg(long, value_enum, default_value_t = SheetFormat::Md)]
        format: SheetFormat,
        /// A JSON file `{problem_id: {name: value}}` of variables given instead of drawn.
        #[arg(long)]
        variables: Option<PathBuf>,
        /// Request limits.
        #[command(flatten)]
        limits: LimitArgs,
    },
    /// A student's answer key.
    Key {
        /// The assignment file (.toml, or JSON).
        assignment: PathBuf,
        /// The student id.
        #[arg(long)]
        student: String,
        /// Output format.
        #[arg(long, value_enum, default_value_t = KeyFormat::Md)]
        format: KeyFormat,
        /// A JSON file `{problem_id: {name: value}}` of variables given instead of drawn.
        #[arg(long)]
        variables: Option<PathBuf>,
        /// Request limits.
        #[command(flatten)]
        limits: LimitArgs,
    },
    /// Grade submissions (JSON/TOML files, one per student, or class CSVs).
    Grade {
        /// The assignment file (.toml, or JSON).
        assignment: PathBuf,
        /// Submission files: .json / .toml (one student) or .csv (a class).
        #[arg(required = true)]
        submissions: Vec<PathBuf>,
        /// A roster CSV (a `student` column): its students without a submission get 0.
        #[arg(long)]
        roster: Option<PathBuf>,
        /// Output format (standard output; ignored with --out).
        #[arg(long, value_enum, default_value_t = GradeFormat::Json)]
        format: GradeFormat,
        /// Write DIR/<student>.json, DIR/<student>.md and DIR/gradebook.csv instead.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Request limits.
        #[command(flatten)]
        limits: LimitArgs,
    },
    /// Gradescope's autograder: grade ROOT/submission for users[0].email of
    /// ROOT/submission_metadata.json, write ROOT/results/results.json (docs/PLATFORMS.md).
    Gradescope {
        /// The assignment file (.toml, or JSON).
        #[arg(long)]
        assignment: PathBuf,
        /// The autograder root.
        #[arg(long, default_value = "/autograder")]
        root: PathBuf,
        /// Request limits.
        #[command(flatten)]
        limits: LimitArgs,
    },
    /// PrairieLearn's external grader: grade ROOT/data/data.json (submitted_answers; params
    /// as the variables) or ROOT/student/, write ROOT/results/results.json (docs/PLATFORMS.md).
    Prairielearn {
        /// The assignment file (.toml, or JSON).
        #[arg(long)]
        assignment: PathBuf,
        /// The grading job's root.
        #[arg(long, default_value = "/grade")]
        root: PathBuf,
        /// Grade only this problem (repeatable; default: every problem).
        #[arg(long = "problem")]
        problems: Vec<String>,
        /// Request limits.
        #[command(flatten)]
        limits: LimitArgs,
    },
}

fn refuse(cmd: &str, e: impl std::fmt::Display) -> ExitCode {
    eprintln!("pulso assignment {cmd}: {e}");
    ExitCode::from(2)
}

fn load(
    cmd: &str,
    path: &Path,
    limits: &LimitArgs,
) -> Result<(Assignment, crate::api::Limits), ExitCode> {
    let limits = limits.limits();
    Assignment::from_path(path, &limits)
        .map(|a| (a, limits))
        .map_err(|e| refuse(cmd, e))
}

fn overrides(cmd: &str, path: Option<&Path>) -> Result<Option<Map<String, Value>>, ExitCode> {
    let Some(p) = path else { return Ok(None) };
    let (v, lines) = file::read_path(p).map_err(|e| refuse(cmd, e))?;
    match v {
        Value::Object(m) => Ok(Some(m)),
        _ => Err(refuse(
            cmd,
            lines.error(crate::error::ApiError::invalid(
                "",
                "the variables file is an object {problem_id: {name: value}}",
            )),
        )),
    }
}

fn print(cmd: &str, text: &str) -> ExitCode {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pulso assignment {cmd}: cannot write the output: {e}");
            ExitCode::from(1)
        }
    }
}

fn pretty(v: &impl serde::Serialize) -> String {
    let mut s =
        serde_json::to_string_pretty(v).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
    s.push('\n');
    s
}

/// A student id as a file name: `/`, `\`, control characters and a leading `.` replaced
/// by `_`.
pub fn file_stem(student: &str) -> String {
    let mut s: String = student
        .chars()
        .map(|c| {
            if c == '/' || c == '\\' || c.is_control() || c == ':' {
                '_'
            } else {
                c
            }
        })
        .collect();
    if s.starts_with('.') || s.is_empty() {
        s.insert(0, '_');
    }
    s
}

/// Reads submission files: JSON/TOML one per student, CSV a class. Every unreadable file
/// is reported (not only the first).
pub fn read_submissions(paths: &[PathBuf]) -> Result<Vec<Submission>, Vec<FileError>> {
    let mut out = Vec::new();
    let mut errors = Vec::new();
    for p in paths {
        let csv = p.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv"));
        if csv {
            let name = p.display().to_string();
            match std::fs::read_to_string(p) {
                Ok(text) => match Submission::class_csv(&text, Some(&name)) {
                    Ok(s) => out.extend(s),
                    Err(e) => errors.push(e),
                },
                Err(e) => errors.push(FileError {
                    file: Some(name),
                    line: None,
                    error: crate::error::ApiError::new(
                        crate::error::ErrorKind::InvalidArgument,
                        format!("cannot be read: {e}"),
                    ),
                }),
            }
        } else {
            match Submission::from_path(p) {
                Ok(s) => out.push(s),
                Err(e) => errors.push(e),
            }
        }
    }
    if errors.is_empty() {
        Ok(out)
    } else {
        Err(errors)
    }
}

fn write_out(dir: &Path, a: &Assignment, results: &[StudentResult]) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let mut used = std::collections::HashSet::new();
    for r in results {
        let mut stem = file_stem(&r.student);
        let mut n = 2;
        while !used.insert(stem.to_lowercase()) {
            stem = format!("{}-{n}", file_stem(&r.student));
            n += 1;
        }
        std::fs::write(dir.join(format!("{stem}.json")), pretty(r))?;
        std::fs::write(dir.join(format!("{stem}.md")), render::feedback_md(a, r))?;
    }
    std::fs::write(dir.join("gradebook.csv"), render::gradebook_csv(a, results))
}

/// Runs a `pulso assignment` subcommand.
pub fn run(cmd: AssignmentCommand) -> ExitCode {
    match cmd {
        AssignmentCommand::Gradescope {
            assignment,
            root,
            limits,
        } => super::platform::gradescope_command(&assignment, &root, &limits.limits()),
        AssignmentCommand::Prairielearn {
            assignment,
            root,
            problems,
            limits,
        } => super::platform::prairielearn_command(&assignment, &root, &problems, &limits.limits()),
        AssignmentCommand::Check {
            assignment,
            format,
            limits,
        } => {
            let (a, _) = match load("check", &assignment, &limits) {
                Ok(x) => x,
                Err(c) => return c,
            };
            let summary = validate::summary(&a);
            match format {
                CheckFormat::Json => print(
                    "check",
                    &pretty(&serde_json::json!({
                        "assignment": a.id,
                        "valid": true,
                        "max_score": a.max_score(),
                        "problems": summary,
                    })),
                ),
                CheckFormat::Text => {
                    let mut s = format!(
                        "{}: valid, {} problems, {} points\n",
                        a.id,
                        a.problems.len(),
                        render::show(&serde_json::json!(a.max_score()))
                    );
                    for p in &summary {
                        let vars: Vec<String> = p
                            .variables
                            .iter()
                            .map(|(k, n)| format!("{k} ({n})"))
                            .collect();
                        s.push_str(&format!(
                            "  {} ({}, {} points): {} variants{}{}\n",
                            p.id,
                            p.op,
                            render::show(&serde_json::json!(p.points)),
                            p.variants,
                            if vars.is_empty() {
                                String::new()
                            } else {
                                format!(" of {}", vars.join(", "))
                            },
                            if p.checked == p.variants {
                                ", every one computed".to_string()
                            } else {
                                format!(", {} computed (every value of every variable)", p.checked)
                            }
                        ));
                    }
                    print("check", &s)
                }
            }
        }
        AssignmentCommand::Sheet {
            assignment,
            student,
            format,
            variables,
            limits,
        } => {
            let (a, _) = match load("sheet", &assignment, &limits) {
                Ok(x) => x,
                Err(c) => return c,
            };
            let over = match overrides("sheet", variables.as_deref()) {
                Ok(o) => o,
                Err(c) => return c,
            };
            let s = match render::sheet(&a, &student, over.as_ref()) {
                Ok(s) => s,
                Err(e) => {
                    return refuse(
                        "sheet",
                        format!(
                            "--variables: {}: {}",
                            e.field.unwrap_or_default(),
                            e.message
                        ),
                    );
                }
            };
            let text = match format {
                SheetFormat::Md => render::sheet_md(&a, &s),
                SheetFormat::Html => render::sheet_html(&a, &s),
                SheetFormat::Json => pretty(&s),
            };
            print("sheet", &text)
        }
        AssignmentCommand::Key {
            assignment,
            student,
            format,
            variables,
            limits,
        } => {
            let (a, limits) = match load("key", &assignment, &limits) {
                Ok(x) => x,
                Err(c) => return c,
            };
            let over = match overrides("key", variables.as_deref()) {
                Ok(o) => o,
                Err(c) => return c,
            };
            let k = match render::key(&a, &student, over.as_ref(), &limits) {
                Ok(k) => k,
                Err(e) => {
                    return refuse(
                        "key",
                        format!("{}: {}", e.field.unwrap_or_default(), e.message),
                    );
                }
            };
            let text = match format {
                KeyFormat::Md => render::key_md(&a, &student, &k),
                KeyFormat::Json => pretty(&render::key_json(&student, &k)),
            };
            print("key", &text)
        }
        AssignmentCommand::Grade {
            assignment,
            submissions,
            roster,
            format,
            out,
            limits,
        } => {
            let (a, limits) = match load("grade", &assignment, &limits) {
                Ok(x) => x,
                Err(c) => return c,
            };
            let subs = match read_submissions(&submissions) {
                Ok(s) => s,
                Err(errors) => {
                    for e in &errors {
                        eprintln!("pulso assignment grade: {e}");
                    }
                    return ExitCode::from(2);
                }
            };
            let roster = match roster {
                None => None,
                Some(p) => {
                    let name = p.display().to_string();
                    let text = match std::fs::read_to_string(&p) {
                        Ok(t) => t,
                        Err(e) => return refuse("grade", format!("{name}: cannot be read: {e}")),
                    };
                    match Roster::from_csv(&text, Some(&name)) {
                        Ok(r) => Some(r),
                        Err(e) => return refuse("grade", e),
                    }
                }
            };
            let class = match grade_class(&a, &subs, roster.as_ref(), None, &limits) {
                Ok(c) => c,
                Err(e) => return refuse("grade", e.message),
            };
            for w in &class.warnings {
                eprintln!("pulso assignment grade: warning: {w}");
            }
            for r in &class.results {
                for u in &r.unmatched {
                    eprintln!(
                        "pulso assignment grade: warning: {}: {}{}: {}",
                        r.student, u.problem, u.field, u.message
                    );
                }
            }
            if let Some(dir) = out {
                return match write_out(&dir, &a, &class.results) {
                    Ok(()) => {
                        eprintln!(
                            "pulso assignment grade: {} students graded; wrote {}",
                            class.results.len(),
                            dir.display()
                        );
                        ExitCode::SUCCESS
                    }
                    Err(e) => {
                        eprintln!(
                            "pulso assignment grade: cannot write {}: {e}",
                            dir.display()
                        );
                        ExitCode::from(1)
                    }
                };
            }
            let text = match format {
                GradeFormat::Json => pretty(&class.results),
                GradeFormat::Csv => render::gradebook_csv(&a, &class.results),
                GradeFormat::Md => class
                    .results
                    .iter()
                    .map(|r| render::feedback_md(&a, r))
                    .collect::<Vec<_>>()
                    .join("\n---\n\n"),
            };
            print("grade", &text)
        }
    }
}
