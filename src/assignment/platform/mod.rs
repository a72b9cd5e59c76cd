//! Grading platforms: Gradescope's autograder and PrairieLearn's external grader
//! (docs/PLATFORMS.md has both specifications, with their sources).
//!
//! A platform mode reads one submission from the directory layout the platform prepares,
//! grades it through the assignment core (one comparison, the verdicts of `grade`), and
//! writes the platform's `results/results.json`. The file is written in every case that
//! leaves a writable root: a submission that cannot be read at all gets a valid results
//! file that says why (Gradescope: score 0 and `output`; PrairieLearn: `gradable: false`
//! and `message`), and so does an assignment file that does not validate (the teacher's
//! error, reported as such). Writing is atomic (a temporary file renamed over
//! results.json), so a platform never reads half a file.
//!
//! Exit status: 0 once results.json is written (PrairieLearn reads the file only after an
//! exit code 0; Gradescope reads it regardless), 1 when it could not be written.
//!
//! The platform code sees the assignment through [`Course`], implemented by the
//! assignment core; it never grades by itself.

pub mod core;
pub mod gradescope;
pub mod prairielearn;

use std::fs;
use std::io::{self, Read};
use std::path::Path;

use serde_json::{Map, Value};

/// The largest submission or data file a platform mode reads (bytes); a larger file is
/// reported as unreadable (the platform results say so) instead of being read.
pub const MAX_INPUT_BYTES: u64 = 4 << 20;

/// One answered field of one problem as the platform shows it.
#[derive(Clone, Debug, PartialEq)]
pub struct FieldOutcome {
    /// The field's JSON pointer in the problem's response (`/system`, `/info/overshoot`).
    pub field: String,
    /// Points earned (the field's points when its verdict is `correct`, else 0).
    pub points: f64,
    /// The field's points in the assignment.
    pub max_points: f64,
    /// `correct`, `incorrect`, `invalid` (grade's verdicts) or `missing` (no answer).
    pub verdict: String,
    /// The feedback sentence: grade's diagnosis, or why the answer could not be read.
    pub message: String,
}

/// One problem of a graded submission.
#[derive(Clone, Debug, PartialEq)]
pub struct ProblemOutcome {
    /// The problem id (`q1`).
    pub id: String,
    /// The problem's title, when the assignment gives one.
    pub title: Option<String>,
    /// Points earned in this problem.
    pub score: f64,
    /// The problem's points.
    pub max_score: f64,
    /// One entry per asked field, in the assignment's order.
    pub fields: Vec<FieldOutcome>,
}

/// A graded submission.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// The student id the variant was drawn for.
    pub student: String,
    /// Whose work the summary names: `student ana@uni.edu`, or where the variables came
    /// from when no student is known (`PrairieLearn variant 1004`).
    pub label: String,
    /// The assignment id.
    pub assignment: String,
    /// Points earned.
    pub score: f64,
    /// The assignment's points (of the problems graded).
    pub max_score: f64,
    /// The problems, in the assignment's order.
    pub problems: Vec<ProblemOutcome>,
    /// What else the grader has to say: answers to unknown problems or fields, etc.
    pub notes: Vec<String>,
}

/// An asked field of the assignment, for the results of a submission that cannot be read
/// (every test listed with 0 points, so that the totals still add up).
#[derive(Clone, Debug, PartialEq)]
pub struct Asked {
    /// The problem id.
    pub problem: String,
    /// The problem's title.
    pub title: Option<String>,
    /// The field's JSON pointer.
    pub field: String,
    /// The field's points.
    pub points: f64,
}

/// The format of a submission file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SubmissionFormat {
    /// `{"student", "answers": {"q1": {...}}}`
    Json,
    /// The same schema in TOML.
    Toml,
    /// A header row with `student` and `q1.system`-style columns, one row per student.
    Csv,
}

impl SubmissionFormat {
    /// The format named by a file's extension (case-insensitive).
    pub fn of_path(path: &Path) -> Option<SubmissionFormat> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "json" => Some(SubmissionFormat::Json),
            "toml" => Some(SubmissionFormat::Toml),
            "csv" => Some(SubmissionFormat::Csv),
            _ => None,
        }
    }
}

/// A submission as the core read it.
#[derive(Clone, Debug, PartialEq)]
pub struct ParsedSubmission {
    /// The student named in the submission, if it names one.
    pub student: Option<String>,
    /// `{"q1": {"system": ...}, ...}`: grade's `answer` shape per problem.
    pub answers: Map<String, Value>,
}

/// Whose variant is graded: the student id the variables are drawn for, and variables
/// given explicitly per problem id (`{"q1": {"K": 2}}`, a platform that draws its own
/// parameters, e.g. PrairieLearn's `params`), which take the place of the drawn ones.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variant<'a> {
    /// The student id (the sheets' and key's function of seed, student, problem).
    pub student: &'a str,
    /// Explicit variables per problem id, over the drawn ones.
    pub explicit: Option<&'a Map<String, Value>>,
}

/// The assignment as a platform mode needs it; implemented by the assignment core.
pub trait Course {
    /// The assignment id.
    fn id(&self) -> &str;
    /// Every asked field, problem by problem, in the assignment's order.
    fn asked(&self) -> Vec<Asked>;
    /// The variables each problem uses (problem id → variable names), for explicit
    /// variables (PrairieLearn `params`).
    fn variables(&self) -> Vec<(String, Vec<String>)>;
    /// Reads a submission file's text (one student; a CSV with one row, or several rows
    /// of which `student` picks one).
    fn parse_submission(
        &self,
        text: &str,
        format: SubmissionFormat,
        student: Option<&str>,
    ) -> Result<ParsedSubmission, String>;
    /// Answers given as flat `problem.field.path` keys (CSV columns; PrairieLearn answer
    /// names), each value read as a CSV cell is when it is a string.
    fn answers_from_flat(&self, flat: &Map<String, Value>) -> Result<Map<String, Value>, String>;
    /// Grades the answers of the given problems (`None`: every problem).
    fn grade(
        &self,
        variant: Variant<'_>,
        answers: &Map<String, Value>,
        problems: Option<&[String]>,
    ) -> Result<Outcome, String>;
}

/// Loads the assignment for a platform mode: the validated assignment, or the sentence
/// the results file gives when it does not load (file, line, pointer, what is wrong).
pub fn load_assignment(
    path: &Path,
    limits: &crate::api::Limits,
) -> Result<crate::assignment::Assignment, String> {
    crate::assignment::Assignment::from_path(path, limits).map_err(|e| e.to_string())
}

/// `pulso assignment gradescope`: grades `root`'s submission, writes its results.json;
/// exit status 0 once it is written, 1 when it cannot be.
pub fn gradescope_command(
    assignment: &Path,
    root: &Path,
    limits: &crate::api::Limits,
) -> std::process::ExitCode {
    let loaded = load_assignment(assignment, limits);
    let course = loaded.as_ref().map(|a| core::Graded {
        assignment: a,
        limits,
    });
    let course = match &course {
        Ok(c) => Ok(c as &dyn Course),
        Err(e) => Err((*e).clone()),
    };
    finish("gradescope", root, gradescope::run(course, root))
}

/// `pulso assignment prairielearn`: as [`gradescope_command`] for PrairieLearn; `problems`
/// (may be empty: every problem) limits the graded problems.
pub fn prairielearn_command(
    assignment: &Path,
    root: &Path,
    problems: &[String],
    limits: &crate::api::Limits,
) -> std::process::ExitCode {
    let loaded = load_assignment(assignment, limits);
    let course = loaded.as_ref().map(|a| core::Graded {
        assignment: a,
        limits,
    });
    let course = match &course {
        Ok(c) => Ok(c as &dyn Course),
        Err(e) => Err((*e).clone()),
    };
    let problems = (!problems.is_empty()).then_some(problems);
    finish(
        "prairielearn",
        root,
        prairielearn::run(course, root, problems),
    )
}

/// The exit status, and one line on standard error for the platform's log (Gradescope
/// shows it to instructors only; PrairieLearn in the job log).
fn finish(mode: &str, root: &Path, r: io::Result<Value>) -> std::process::ExitCode {
    let path = root.join("results").join("results.json");
    match r {
        Ok(v) => {
            let what = match (v.get("gradable"), v.get("score")) {
                (Some(Value::Bool(false)), _) => format!(
                    "not gradable: {}",
                    v.get("message").and_then(Value::as_str).unwrap_or("")
                ),
                (_, Some(s)) => format!("score {s}"),
                _ => String::new(),
            };
            eprintln!("pulso assignment {mode}: wrote {} ({what})", path.display());
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!(
                "pulso assignment {mode}: cannot write {}: {e}",
                path.display()
            );
            std::process::ExitCode::from(1)
        }
    }
}

/// Reads a file of at most [`MAX_INPUT_BYTES`] as UTF-8 text; the error is a sentence for
/// the student or the teacher ("answers.json is not UTF-8 text").
pub fn read_text(path: &Path, name: &str) -> Result<String, String> {
    let f =
        fs::File::open(path).map_err(|e| format!("{name} cannot be opened: {}", io_reason(&e)))?;
    let mut buf = Vec::new();
    f.take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut buf)
        .map_err(|e| format!("{name} cannot be read: {}", io_reason(&e)))?;
    if buf.len() as u64 > MAX_INPUT_BYTES {
        return Err(format!(
            "{name} is larger than {} MiB; a submission is a small text file",
            MAX_INPUT_BYTES >> 20
        ));
    }
    String::from_utf8(buf).map_err(|e| {
        format!(
            "{name} is not UTF-8 text (invalid byte at offset {}); save it as UTF-8 JSON, TOML or CSV",
            e.utf8_error().valid_up_to()
        )
    })
}

fn io_reason(e: &io::Error) -> String {
    match e.kind() {
        io::ErrorKind::NotFound => "no such file".into(),
        io::ErrorKind::PermissionDenied => "permission denied".into(),
        _ => e.to_string(),
    }
}

/// Writes `ROOT/results/results.json` (the directory made when missing: PrairieLearn does
/// not create it), pretty-printed with a final newline, through a temporary file renamed
/// over the target.
pub fn write_results(root: &Path, results: &Value) -> io::Result<std::path::PathBuf> {
    let dir = root.join("results");
    fs::create_dir_all(&dir)?;
    let path = dir.join("results.json");
    let tmp = dir.join(".results.json.tmp");
    let mut text = serde_json::to_string_pretty(results).map_err(io::Error::other)?;
    text.push('\n');
    fs::write(&tmp, text)?;
    fs::rename(&tmp, &path)?;
    Ok(path)
}

/// A number of points as text: integers without a fraction, others with up to 3 decimals.
pub fn points_text(x: f64) -> String {
    if x.fract() == 0.0 && x.abs() < 1e15 {
        format!("{}", x as i64)
    } else {
        let s = format!("{x:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// Rounds points to 1e-9 so that sums such as 0.1 + 0.2 print as the teacher wrote them.
pub fn round_points(x: f64) -> f64 {
    (x * 1e9).round() / 1e9
}

/// The summary lines every platform shows: the total, then one line per problem.
pub fn summary(o: &Outcome) -> String {
    let mut s = format!(
        "{}: {} of {} points ({}).\n",
        o.assignment,
        points_text(o.score),
        points_text(o.max_score),
        o.label
    );
    for p in &o.problems {
        let title = p
            .title
            .as_deref()
            .map(|t| format!(" ({t})"))
            .unwrap_or_default();
        s.push_str(&format!(
            "{}{title}: {} of {}\n",
            p.id,
            points_text(p.score),
            points_text(p.max_score)
        ));
    }
    for n in &o.notes {
        s.push_str(&format!("note: {n}\n"));
    }
    s
}

/// The test name both platforms show for a field: `q1 /system`.
pub fn test_name(problem: &str, field: &str) -> String {
    format!("{problem} {field}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_print_as_written() {
        assert_eq!(points_text(4.0), "4");
        assert_eq!(points_text(0.5), "0.5");
        assert_eq!(points_text(round_points(0.1 + 0.2)), "0.3");
        assert_eq!(points_text(2.0 / 3.0), "0.667");
    }

    #[test]
    fn formats_from_extensions() {
        assert_eq!(
            SubmissionFormat::of_path(Path::new("a/answers.JSON")),
            Some(SubmissionFormat::Json)
        );
        assert_eq!(
            SubmissionFormat::of_path(Path::new("answers.toml")),
            Some(SubmissionFormat::Toml)
        );
        assert_eq!(
            SubmissionFormat::of_path(Path::new("class.csv")),
            Some(SubmissionFormat::Csv)
        );
        assert_eq!(SubmissionFormat::of_path(Path::new("answers.txt")), None);
        assert_eq!(SubmissionFormat::of_path(Path::new("answers")), None);
    }

    #[test]
    fn read_text_reasons() {
        let dir = std::env::temp_dir().join(format!("pulso-platform-read-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let bin = dir.join("answers.json");
        fs::write(&bin, [0x7b, 0xff, 0xfe, 0x7d]).unwrap();
        let e = read_text(&bin, "answers.json").unwrap_err();
        assert!(e.contains("not UTF-8") && e.contains("offset 1"), "{e}");
        let e = read_text(&dir.join("nope.json"), "nope.json").unwrap_err();
        assert_eq!(e, "nope.json cannot be opened: no such file");
        let ok = dir.join("ok.json");
        fs::write(&ok, "{\"a\": 1}").unwrap();
        assert_eq!(read_text(&ok, "ok.json").unwrap(), "{\"a\": 1}");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn results_are_written_whole_and_the_directory_made() {
        let root =
            std::env::temp_dir().join(format!("pulso-platform-write-{}", std::process::id()));
        let _ = fs::remove_dir_all(&root);
        let p = write_results(&root, &serde_json::json!({"score": 1})).unwrap();
        assert_eq!(p, root.join("results/results.json"));
        assert_eq!(fs::read_to_string(&p).unwrap(), "{\n  \"score\": 1\n}\n");
        assert!(!root.join("results/.results.json.tmp").exists());
        fs::remove_dir_all(&root).unwrap();
    }
}
