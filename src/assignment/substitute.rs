//! `{name}` substitution in the strings of a problem (its params, statement, title).
//!
//! * `{name}`, where `name` is an identifier (`[A-Za-z_][A-Za-z0-9_]*`), is replaced by the
//!   variable's value: a number in its shortest round-trip decimal form (`0.5`, `2`,
//!   `1.3`), a string as it is. A variable that is not defined is an error.
//! * A string that is only `"{name}"` becomes the value itself (a JSON number stays a
//!   number: `ts = "{T}"` gives `"ts": 0.5`).
//! * `{{` and `}}` write `{` and `}`; any other brace (`e^{-sT}`, `{1}`) is left as written.

use serde_json::{Map, Value};

use crate::error::{ApiError, pointer_token};

fn is_ident(s: &str) -> bool {
    let mut c = s.chars();
    c.next()
        .is_some_and(|f| f.is_ascii_alphabetic() || f == '_')
        && c.all(|x| x.is_ascii_alphanumeric() || x == '_')
}

/// A value as text: a number's shortest round-trip decimal, a string itself, else JSON.
pub fn text_of(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Number(n) => match (n.as_i64(), n.as_f64()) {
            (Some(i), _) => i.to_string(),
            (None, Some(x)) => format!("{x}"),
            _ => n.to_string(),
        },
        other => other.to_string(),
    }
}

/// The names `{name}` refers to in `s`, in order (with repeats).
pub fn names_in(s: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let b = s.as_bytes();
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'{' if b.get(i + 1) == Some(&b'{') => i += 2,
            b'}' if b.get(i + 1) == Some(&b'}') => i += 2,
            b'{' => {
                if let Some(len) = s[i + 1..].find('}')
                    && is_ident(&s[i + 1..i + 1 + len])
                {
                    out.push(&s[i + 1..i + 1 + len]);
                    i += len + 2;
                } else {
                    i += 1;
                }
            }
            _ => i += 1,
        }
    }
    out
}

/// `s` with its `{name}`s replaced from `vars`; `ptr` names the string in errors.
pub fn string(s: &str, vars: &Map<String, Value>, ptr: &str) -> Result<Value, ApiError> {
    if let Some(inner) = s.strip_prefix('{').and_then(|r| r.strip_suffix('}'))
        && is_ident(inner)
    {
        return vars
            .get(inner)
            .cloned()
            .ok_or_else(|| undefined(inner, vars, ptr));
    }
    let mut out = String::with_capacity(s.len());
    let b = s.as_bytes();
    let mut i = 0;
    let mut start = 0;
    while i < b.len() {
        match b[i] {
            b'{' if b.get(i + 1) == Some(&b'{') => {
                out.push_str(&s[start..i]);
                out.push('{');
                i += 2;
                start = i;
            }
            b'}' if b.get(i + 1) == Some(&b'}') => {
                out.push_str(&s[start..i]);
                out.push('}');
                i += 2;
                start = i;
            }
            b'{' => {
                let name = s[i + 1..]
                    .find('}')
                    .map(|len| &s[i + 1..i + 1 + len])
                    .filter(|n| is_ident(n));
                match name {
                    Some(n) => {
                        let v = vars.get(n).ok_or_else(|| undefined(n, vars, ptr))?;
                        out.push_str(&s[start..i]);
                        out.push_str(&text_of(v));
                        i += n.len() + 2;
                        start = i;
                    }
                    None => i += 1,
                }
            }
            _ => i += 1,
        }
    }
    out.push_str(&s[start..]);
    Ok(Value::String(out))
}

fn undefined(name: &str, vars: &Map<String, Value>, ptr: &str) -> ApiError {
    let known: Vec<&str> = vars.keys().map(String::as_str).collect();
    ApiError::invalid(
        ptr,
        format!(
            "{{{name}}} names no variable of this problem; {} (write {{{{ and }}}} for literal braces)",
            if known.is_empty() {
                "it defines none".to_string()
            } else {
                format!("its variables: {}", known.join(", "))
            }
        ),
    )
}

/// `v` with every string substituted (see the module documentation); `ptr` is `v`'s pointer.
pub fn value(v: &Value, vars: &Map<String, Value>, ptr: &str) -> Result<Value, ApiError> {
    Ok(match v {
        Value::String(s) => string(s, vars, ptr)?,
        Value::Array(a) => Value::Array(
            a.iter()
                .enumerate()
                .map(|(i, x)| value(x, vars, &format!("{ptr}/{i}")))
                .collect::<Result<_, _>>()?,
        ),
        Value::Object(o) => Value::Object(
            o.iter()
                .map(|(k, x)| {
                    Ok((
                        k.clone(),
                        value(x, vars, &format!("{ptr}/{}", pointer_token(k)))?,
                    ))
                })
                .collect::<Result<_, ApiError>>()?,
        ),
        other => other.clone(),
    })
}

/// Every `{name}` used anywhere in the strings of `v`, with the pointer of its string.
pub fn uses(v: &Value, ptr: &str, out: &mut Vec<(String, String)>) {
    match v {
        Value::String(s) => {
            for n in names_in(s) {
                out.push((n.to_string(), ptr.to_string()));
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                uses(x, &format!("{ptr}/{i}"), out);
            }
        }
        Value::Object(o) => {
            for (k, x) in o {
                uses(x, &format!("{ptr}/{}", pointer_token(k)), out);
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn vars() -> Map<String, Value> {
        json!({"K": 2, "a": 1.5, "T": 0.1, "m": "zoh"})
            .as_object()
            .cloned()
            .unwrap()
    }

    #[test]
    fn numbers_are_written_shortest_and_whole_strings_become_values() {
        let v = vars();
        assert_eq!(
            string("{K}/(s+{a}) T={T} {m}", &v, "/x").unwrap(),
            json!("2/(s+1.5) T=0.1 zoh")
        );
        assert_eq!(string("{T}", &v, "/x").unwrap(), json!(0.1));
        assert_eq!(string("{K}", &v, "/x").unwrap(), json!(2));
        assert_eq!(string("{m}", &v, "/x").unwrap(), json!("zoh"));
    }

    #[test]
    fn literal_braces_and_other_braces_stay() {
        let v = vars();
        assert_eq!(
            string("e^{-sT} {{K}} {1} {K}", &v, "/x").unwrap(),
            json!("e^{-sT} {K} {1} 2")
        );
    }

    #[test]
    fn an_undefined_variable_is_named_with_its_pointer() {
        let e = value(&json!({"s": ["{K}", "{tau}"]}), &vars(), "/params").unwrap_err();
        assert_eq!(e.field.as_deref(), Some("/params/s/1"));
        assert!(
            e.message.contains("{tau} names no variable"),
            "{}",
            e.message
        );
        let mut u = Vec::new();
        uses(&json!({"s": ["{K}", "x {tau}"]}), "/p", &mut u);
        assert_eq!(
            u,
            vec![
                ("K".into(), "/p/s/0".into()),
                ("tau".into(), "/p/s/1".into())
            ]
        );
    }
}
