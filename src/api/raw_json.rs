//! JSON text assembled by hand for the hottest parts of the answers (the system object of
//! the c2d, feedback, analyze, compare and steady_state answers) and spliced into
//! serde_json's output as it is.
//!
//! serde_json escapes every object key byte by byte and sends every value through its
//! serializer's state machine: for the system object of a 2nd-order c2d (8 keys, 3 complex
//! numbers of 2 keys each, 13 numbers) that was ~1 800 instructions of a `pulso batch` item's
//! ~28 900, on top of the numbers' digits (callgrind, before and after). Written here, keys are
//! literals and numbers go straight to the formatter. The bytes are exactly serde_json's: numbers through serde_json's own
//! [`CompactFormatter`] (shortest round-trip digits; `null` for NaN and infinities, as
//! serde_json writes them), strings through `serde_json::to_writer`, literals in the derived
//! field order. Each writer is tested against the derived encoding.

use serde::Serializer;
use serde::ser::SerializeStruct;
use serde_json::ser::{CompactFormatter, Formatter};

use super::json_out::JsonOut;

/// serde_json's name for raw JSON text (what `serde_json::value::RawValue` serialises as): a
/// struct of this name whose one field has this name is written as the field's text, as it
/// is by `serde_json::Serializer`, parsed into a `Value` by `serde_json::to_value`. Answers
/// are only ever encoded by serde_json (a test checks this equals `RawValue`'s encoding, so a
/// serde_json that renamed it would fail the build's tests, not the answers).
const RAW_VALUE_TOKEN: &str = "$serde_json::private::RawValue";

/// Serialises `json` (well-formed JSON text) as raw JSON: serde_json writes it unchanged.
pub fn serialize_raw<S: Serializer>(s: S, json: &str) -> Result<S::Ok, S::Error> {
    let mut raw = s.serialize_struct(RAW_VALUE_TOKEN, 1)?;
    raw.serialize_field(RAW_VALUE_TOKEN, json)?;
    raw.end()
}

/// JSON text being assembled: every method appends UTF-8 (literals are `&str`, numbers are
/// ASCII digits, strings are serde_json's escaping of a `&str`), so the text is a `str`
/// without checking it again.
pub struct JsonText {
    buf: Vec<u8>,
}

impl JsonText {
    /// Empty, with room for `capacity` bytes.
    pub fn with_capacity(capacity: usize) -> Self {
        JsonText {
            buf: Vec::with_capacity(capacity),
        }
    }

    /// Appends literal JSON text (keys, punctuation).
    #[inline]
    pub fn literal(&mut self, text: &'static str) {
        self.buf.extend_from_slice(text.as_bytes());
    }

    /// Appends `x` as serde_json writes an `f64`: the shortest digits that read back as `x`,
    /// `null` when it is NaN or infinite.
    #[inline]
    pub fn f64(&mut self, x: f64) {
        if x.is_finite() {
            // (writing to a Vec cannot fail)
            let _ = CompactFormatter.write_f64(&mut JsonOut(&mut self.buf), x);
        } else {
            self.literal("null");
        }
    }

    /// Appends `x` as serde_json writes an `Option<f64>` (`null` for `None`).
    #[inline]
    pub fn opt_f64(&mut self, x: Option<f64>) {
        match x {
            Some(v) => self.f64(v),
            None => self.literal("null"),
        }
    }

    /// Appends `n` as serde_json writes a `u64`.
    #[inline]
    pub fn u64(&mut self, n: u64) {
        let _ = CompactFormatter.write_u64(&mut JsonOut(&mut self.buf), n);
    }

    /// Appends `xs` as serde_json writes a `[f64]`.
    pub fn f64_array(&mut self, xs: &[f64]) {
        self.literal("[");
        for (i, &x) in xs.iter().enumerate() {
            if i > 0 {
                self.literal(",");
            }
            self.f64(x);
        }
        self.literal("]");
    }

    /// Appends `s` as serde_json writes a string (quoted and escaped by serde_json itself).
    pub fn string(&mut self, s: &str) {
        let _ = serde_json::to_writer(JsonOut(&mut self.buf), s);
    }

    /// The text.
    pub fn as_str(&self) -> &str {
        // SAFETY: `buf` is only ever appended to by the methods above, each of which appends
        // valid UTF-8 (a `&str`'s bytes, ASCII digits, or serde_json's encoding of a `&str`,
        // which escapes at ASCII bytes only), and a concatenation of UTF-8 texts is UTF-8.
        unsafe { std::str::from_utf8_unchecked(&self.buf) }
    }

    /// Serialises the text as raw JSON ([`serialize_raw`]).
    pub fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        serialize_raw(s, self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Serialize;
    use serde_json::value::RawValue;

    struct Raw<'a>(&'a str);

    /// serde_json's text of a value (the reference).
    fn want<T: Serialize + ?Sized>(v: &T) -> String {
        serde_json::to_string(v).unwrap()
    }

    impl Serialize for Raw<'_> {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            serialize_raw(s, self.0)
        }
    }

    #[test]
    fn raw_text_is_written_as_serde_json_writes_a_raw_value() {
        for text in [r#"{"a":[1,2.5,null],"b":"x\"y"}"#, "[]", "-0.0", r#""é""#] {
            let raw = RawValue::from_string(text.to_string()).unwrap();
            assert_eq!(
                serde_json::to_string(&Raw(text)).unwrap(),
                serde_json::to_string(&raw).unwrap()
            );
            assert_eq!(serde_json::to_string(&Raw(text)).unwrap(), text);
            // nested, and into a Value
            assert_eq!(
                serde_json::to_string(&vec![Raw(text), Raw(text)]).unwrap(),
                format!("[{text},{text}]")
            );
            assert_eq!(
                serde_json::to_value(Raw(text)).unwrap(),
                serde_json::from_str::<serde_json::Value>(text).unwrap()
            );
        }
    }

    #[test]
    fn numbers_and_strings_are_serde_jsons() {
        let xs = [
            0.0,
            -0.0,
            1.0,
            -2.5,
            0.1,
            1.0 / 3.0,
            1e300,
            -1e-300,
            5e-324,
            f64::MAX,
            f64::MIN_POSITIVE,
            123456789.0,
            1e16,
            1e-7,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        let text = |f: &dyn Fn(&mut JsonText)| {
            let mut t = JsonText::with_capacity(4);
            f(&mut t);
            t.as_str().to_string()
        };
        assert_eq!(text(&|t| t.f64_array(&xs)), want(&xs[..]));
        for &x in &xs {
            assert_eq!(text(&|t| t.f64(x)), want(&x), "{x:e}");
            assert_eq!(text(&|t| t.opt_f64(Some(x))), want(&Some(x)), "{x:e}");
        }
        assert_eq!(text(&|t| t.opt_f64(None)), "null");
        assert_eq!(text(&|t| t.f64_array(&[])), "[]");
        for n in [0u64, 7, 10, 99, 12345, u64::MAX] {
            assert_eq!(text(&|t| t.u64(n)), want(&n));
        }
        for s in [
            "",
            "z",
            "(z - 0.5) / (z^2 + 1)",
            "q\"b\\s/\n\t\u{1}\u{7f}é€😀",
        ] {
            assert_eq!(text(&|t| t.string(s)), want(s));
        }
        // pieces in a row, through serialize
        let mut t = JsonText::with_capacity(0);
        t.literal("{\"a\":");
        t.f64(0.1);
        t.literal(",\"b\":");
        t.string("é\"");
        t.literal("}");
        assert_eq!(
            serde_json::to_string(&Raw(t.as_str())).unwrap(),
            r#"{"a":0.1,"b":"é\""}"#
        );
    }
}
