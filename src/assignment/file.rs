//! Reading an assignment (or a submission) from TOML or JSON into one JSON value, and the
//! schema of the assignment file. TOML is converted value by value (integers stay
//! integers, datetimes become their text) while the line of every value is recorded by
//! its JSON pointer, so that every later error — found on the JSON form, named by a JSON
//! pointer — can also name the line of the TOML file it comes from.

use std::collections::BTreeMap;
use std::fmt;

use serde::{Deserialize, Serialize};
use serde_json::{Map, Number, Value};
use toml::de::{DeTable, DeValue};

use crate::api::grade::GradeTolerance;
use crate::error::{ApiError, ErrorKind, pointer_token};

/// An error in an assignment or submission file: the file (when read from one), the line
/// (TOML files and CSV; JSON is named by pointer only), and the error with its JSON pointer.
#[derive(Clone, Debug, PartialEq)]
pub struct FileError {
    /// The file's name as given (None for a value given directly, e.g. over HTTP).
    pub file: Option<String>,
    /// The 1-based line of the file the error is about, when known.
    pub line: Option<usize>,
    /// What is wrong, with the JSON pointer of the offending member in the JSON form.
    pub error: ApiError,
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(file) = &self.file {
            write!(f, "{file}")?;
            if let Some(l) = self.line {
                write!(f, ":{l}")?;
            }
            write!(f, ": ")?;
        } else if let Some(l) = self.line {
            write!(f, "line {l}: ")?;
        }
        match self.error.field.as_deref() {
            Some(p) if !p.is_empty() => write!(f, "{p}: {}", self.error.message),
            _ => write!(f, "{}", self.error.message),
        }
    }
}

impl std::error::Error for FileError {}

impl FileError {
    /// The error as the doors report it, its pointer under `prefix` (e.g. `/assignment`);
    /// the line, when known, leads the message.
    pub fn into_api(self, prefix: &str) -> ApiError {
        let mut e = self.error.under(prefix);
        if let Some(l) = self.line {
            e.message = format!("line {l}: {}", e.message);
        }
        e
    }
}

/// Where the values of a parsed file came from: pointer -> 1-based line (TOML only).
#[derive(Clone, Debug, Default)]
pub struct Lines {
    /// The file name as given.
    pub file: Option<String>,
    map: BTreeMap<String, usize>,
}

impl Lines {
    /// For a value given directly (no file, no lines).
    pub fn none() -> Self {
        Lines::default()
    }

    /// The line of the value at `pointer`, or of its nearest enclosing value that has one.
    pub fn line_of(&self, pointer: &str) -> Option<usize> {
        let mut p = pointer;
        loop {
            if let Some(l) = self.map.get(p) {
                return Some(*l);
            }
            match p.rfind('/') {
                Some(i) => p = &p[..i],
                None => return None,
            }
        }
    }

    /// `error` located in this file.
    pub fn error(&self, error: ApiError) -> FileError {
        let line = error.field.as_deref().and_then(|p| self.line_of(p));
        FileError {
            file: self.file.clone(),
            line,
            error,
        }
    }
}

/// 1-based line of byte `offset` of `text`.
fn line_at(text: &str, offset: usize) -> usize {
    let end = text.floor_char_boundary(offset.min(text.len()));
    text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// Parses TOML text into its JSON form and the lines of its values. `name` names the file
/// in errors.
pub fn toml_to_json(text: &str, name: Option<&str>) -> Result<(Value, Lines), FileError> {
    let mut lines = Lines {
        file: name.map(str::to_string),
        map: BTreeMap::new(),
    };
    let doc = DeTable::parse(text).map_err(|e| {
        let line = e.span().map(|s| line_at(text, s.start));
        FileError {
            file: lines.file.clone(),
            line,
            error: ApiError::new(
                ErrorKind::InvalidArgument,
                format!("not valid TOML: {}", e.message().trim_end()),
            ),
        }
    })?;
    let mut out = Map::new();
    for (k, v) in doc.get_ref() {
        let ptr = format!("/{}", pointer_token(k.get_ref()));
        lines.map.insert(ptr.clone(), line_at(text, k.span().start));
        let j = convert(v.get_ref(), &ptr, text, &mut lines)?;
        out.insert(k.get_ref().to_string(), j);
    }
    Ok((Value::Object(out), lines))
}

fn convert(v: &DeValue<'_>, ptr: &str, text: &str, lines: &mut Lines) -> Result<Value, FileError> {
    let bad = |lines: &Lines, msg: String| FileError {
        file: lines.file.clone(),
        line: lines.line_of(ptr),
        error: ApiError::invalid(ptr, msg),
    };
    Ok(match v {
        DeValue::String(s) => Value::String(s.to_string()),
        DeValue::Boolean(b) => Value::Bool(*b),
        DeValue::Datetime(d) => Value::String(d.to_string()),
        DeValue::Integer(i) => {
            let digits: String = i.as_str().chars().filter(|c| *c != '_').collect();
            let (neg, body) = match digits.strip_prefix('-') {
                Some(b) => (true, b.to_string()),
                None => (false, digits.trim_start_matches('+').to_string()),
            };
            let body = body
                .trim_start_matches("0x")
                .trim_start_matches("0o")
                .trim_start_matches("0b");
            let n = i64::from_str_radix(body, i.radix())
                .map(|n| if neg { -n } else { n })
                .map_err(|_| bad(lines, format!("the integer {} is out of range", i.as_str())))?;
            Value::Number(Number::from(n))
        }
        DeValue::Float(f) => {
            let digits: String = f.as_str().chars().filter(|c| *c != '_').collect();
            let x: f64 = digits.parse().unwrap_or(f64::NAN);
            match Number::from_f64(x) {
                Some(n) => Value::Number(n),
                None => {
                    return Err(bad(
                        lines,
                        format!(
                            "{} is not a finite number; NaN and infinity are not accepted",
                            f.as_str()
                        ),
                    ));
                }
            }
        }
        DeValue::Array(a) => {
            let mut out = Vec::with_capacity(a.len());
            for (i, e) in a.iter().enumerate() {
                let p = format!("{ptr}/{i}");
                lines.map.insert(p.clone(), line_at(text, e.span().start));
                out.push(convert(e.get_ref(), &p, text, lines)?);
            }
            Value::Array(out)
        }
        DeValue::Table(t) => {
            let mut out = Map::new();
            for (k, e) in t {
                let p = format!("{ptr}/{}", pointer_token(k.get_ref()));
                lines.map.insert(p.clone(), line_at(text, k.span().start));
                out.insert(
                    k.get_ref().to_string(),
                    convert(e.get_ref(), &p, text, lines)?,
                );
            }
            Value::Object(out)
        }
    })
}

/// Parses JSON text (a file) into a value; syntax errors name the line.
pub fn json_text(text: &str, name: Option<&str>) -> Result<(Value, Lines), FileError> {
    let lines = Lines {
        file: name.map(str::to_string),
        map: BTreeMap::new(),
    };
    match serde_json::from_str::<Value>(text) {
        Ok(v) => Ok((v, lines)),
        Err(e) => {
            let msg = e.to_string();
            let what = msg.rfind(" at line ").map_or(msg.as_str(), |i| &msg[..i]);
            Err(FileError {
                file: lines.file.clone(),
                line: Some(e.line()),
                error: ApiError::new(
                    ErrorKind::InvalidArgument,
                    format!("not valid JSON: {what} (column {})", e.column()),
                ),
            })
        }
    }
}

/// Reads a file of either format by its extension (`.toml`, else JSON).
pub fn read_path(path: &std::path::Path) -> Result<(Value, Lines), FileError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| FileError {
        file: Some(name.clone()),
        line: None,
        error: ApiError::new(ErrorKind::InvalidArgument, format!("cannot be read: {e}")),
    })?;
    if is_toml(path) {
        toml_to_json(&text, Some(&name))
    } else {
        json_text(&text, Some(&name))
    }
}

/// True for a `.toml` file name.
pub fn is_toml(path: &std::path::Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
}

/// A variable's values as written: a list of numbers or strings (one is picked), or a grid
/// `{min, max, step}` (one of min, min + step, ..., max).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(untagged)]
pub enum VariableFile {
    /// The values.
    #[schema(value_type = Vec<Object>)]
    List(Vec<Value>),
    /// An evenly spaced grid.
    Grid(GridFile),
}

/// A grid of values `min, min + step, ..., max`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct GridFile {
    /// First value.
    pub min: f64,
    /// Last value (min plus a whole number of steps).
    pub max: f64,
    /// Spacing (> 0).
    pub step: f64,
}

/// Grading options every problem starts from (`[defaults]`).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct DefaultsFile {
    /// grade's tolerance (rel, abs, per-field overrides).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<GradeTolerance>,
    /// grade's `cancel` for system fields.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cancel: Option<bool>,
    /// grade's `cancel_tolerance`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cancel_tolerance: Option<f64>,
    /// grade's `up_to_gain`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub up_to_gain: Option<bool>,
}

/// One problem as written.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ProblemFile {
    /// The problem's id (`q1`): unique, the key of its answers.
    pub id: String,
    /// A title for sheets and feedback.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub title: Option<String>,
    /// The statement; `{name}` is replaced by the variable's value.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub statement: Option<String>,
    /// The operation whose answer is graded (one `grade` takes).
    pub op: String,
    /// That operation's request; `{name}` is replaced by the variable's value.
    #[schema(value_type = Object)]
    pub params: Value,
    /// The answered fields (JSON pointers into the op's response, or top-level member
    /// names) and their points.
    pub ask: BTreeMap<String, f64>,
    /// The variables a variant is drawn from.
    #[serde(default)]
    pub variables: BTreeMap<String, VariableFile>,
    /// grade's tolerance for this problem (members given here replace the defaults').
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<GradeTolerance>,
    /// grade's `cancel`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cancel: Option<bool>,
    /// grade's `cancel_tolerance`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cancel_tolerance: Option<f64>,
    /// grade's `up_to_gain`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub up_to_gain: Option<bool>,
}

/// The assignment file (TOML, or the same schema as JSON).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct AssignmentFile {
    /// The assignment's id (`tarea-3`).
    pub id: String,
    /// A title for sheets.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub title: Option<String>,
    /// The seed of the variants (an integer from 0 to 2^63 - 1).
    #[serde(default)]
    pub seed: u64,
    /// Options every problem starts from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub defaults: Option<DefaultsFile>,
    /// The problems, in order.
    pub problem: Vec<ProblemFile>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toml_values_keep_their_types_and_lines() {
        let text = "id = \"a\"\nseed = 7\n\n[[problem]]\nid = \"q1\"\nx = 1.5\nn = 0x10\n";
        let (v, lines) = toml_to_json(text, Some("a.toml")).unwrap();
        assert_eq!(v["seed"], serde_json::json!(7));
        assert_eq!(v["problem"][0]["x"], serde_json::json!(1.5));
        assert_eq!(v["problem"][0]["n"], serde_json::json!(16));
        assert_eq!(lines.line_of("/seed"), Some(2));
        assert_eq!(lines.line_of("/problem/0/x"), Some(6));
        assert_eq!(lines.line_of("/problem/0/x/deeper"), Some(6));
    }

    #[test]
    fn a_toml_syntax_error_names_its_line() {
        let e = toml_to_json("id = \"a\"\nseed = = 3\n", Some("f.toml")).unwrap_err();
        assert_eq!(e.line, Some(2));
        assert!(e.to_string().starts_with("f.toml:2: not valid TOML"), "{e}");
    }

    #[test]
    fn toml_nan_is_refused() {
        let e = toml_to_json("x = nan\n", None).unwrap_err();
        assert_eq!(e.error.field.as_deref(), Some("/x"));
        assert_eq!(e.line, Some(1));
    }
}
