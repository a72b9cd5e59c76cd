//! The `system` object of the contract: one of four input forms (tf, zpk, ss, expr) plus
//! `ts` and `delay`, validated into a core [`Tf`] with every error naming its JSON pointer;
//! and the full system object every response carries.

use serde::de::{self, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};

use super::Limits;
use super::raw_json::JsonText;
use crate::core::C64;
use crate::core::CoreError;
use crate::core::linalg::{Mat, Vector};
use crate::core::poly::Poly;
use crate::core::system::convert::{ss_to_tf, zpk_to_tf};
use crate::core::system::display::{display, format_sig};
use crate::core::system::expr::{ParseLimits, parse};
use crate::core::system::{SampleTime, Ss, Tf, Timebase, Zpk};
use crate::error::ApiError;

/// A complex number `{"re": x, "im": y}` (`im` defaults to 0 on input).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Complex {
    /// Real part.
    pub re: f64,
    /// Imaginary part.
    #[serde(default)]
    pub im: f64,
}

impl From<C64> for Complex {
    fn from(z: C64) -> Self {
        // -0.0 prints as "-0.0"; a zero is a zero
        let clean = |v: f64| if v == 0.0 { 0.0 } else { v };
        Complex {
            re: clean(z.re),
            im: clean(z.im),
        }
    }
}

impl From<Complex> for C64 {
    fn from(z: Complex) -> Self {
        C64::new(z.re, z.im)
    }
}

/// A vector given flat (`[1, 0]`) or as rows (`[[1], [0]]` / `[[1, 0]]`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(untagged)]
pub enum VecOrRows {
    /// Flat list.
    Flat(Vec<f64>),
    /// List of rows.
    Rows(Vec<Vec<f64>>),
}

/// A scalar given as a number or as `[[d]]`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(untagged)]
pub enum ScalarOrRows {
    /// A number.
    Scalar(f64),
    /// `[[d]]` or `[d]`.
    Rows(VecOrRows),
}

/// The `system` object as received. Exactly one form: `num`+`den`, `zeros`+`poles`+`gain`,
/// `a`+`b`+`c`+`d`, or `expr`; or a bare string, read as `{"expr": string}` (wherever a
/// system is taken). A full system object returned by the service (which carries num/den
/// and zeros/poles/gain and display) is accepted too and read through num/den.
// The derived (de)serialisers are the inherent `SystemSpec::deserialize`/`serialize`
// (`serde(remote = "Self")`); the trait impls below add the string form in front of them.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(remote = "Self", deny_unknown_fields)]
pub struct SystemSpec {
    /// Numerator, highest power first.
    #[serde(
        default,
        deserialize_with = "num_coefficients",
        skip_serializing_if = "Option::is_none"
    )]
    pub num: Option<Vec<f64>>,
    /// Denominator, highest power first.
    #[serde(
        default,
        deserialize_with = "den_coefficients",
        skip_serializing_if = "Option::is_none"
    )]
    pub den: Option<Vec<f64>>,
    /// Zeros.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zeros: Option<Vec<Complex>>,
    /// Poles.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub poles: Option<Vec<Complex>>,
    /// zpk gain.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gain: Option<f64>,
    /// State matrix (rows).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub a: Option<Vec<Vec<f64>>>,
    /// Input matrix (n×1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub b: Option<VecOrRows>,
    /// Output matrix (1×n).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub c: Option<VecOrRows>,
    /// Feedthrough (1×1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub d: Option<ScalarOrRows>,
    /// Expression in s or z.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub expr: Option<String>,
    /// Sample time in seconds; absent or null = continuous.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ts: Option<f64>,
    /// Delay: seconds (continuous) or whole samples (discrete).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay: Option<f64>,
    /// Ignored on input (present in systems returned by the service).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub display: Option<String>,
}

/// What a system may be, in the words of decoding errors.
pub const SYSTEM_FORMS: &str = "a system: an expression string such as \"5/(s+3)^2\", or an object in one form (num and den, zeros/poles/gain, a/b/c/d, or expr)";

impl<'de> Deserialize<'de> for SystemSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Forms;
        impl<'de> Visitor<'de> for Forms {
            type Value = SystemSpec;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(SYSTEM_FORMS)
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<SystemSpec, E> {
                Ok(SystemSpec {
                    expr: Some(s.to_owned()),
                    ..SystemSpec::default()
                })
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<SystemSpec, A::Error> {
                SystemSpec::deserialize(de::value::MapAccessDeserializer::new(map))
            }
        }
        d.deserialize_any(Forms)
    }
}

impl Serialize for SystemSpec {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        SystemSpec::serialize(self, s)
    }
}

fn num_coefficients<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<f64>>, D::Error> {
    d.deserialize_any(Coefficients("num"))
}

fn den_coefficients<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<f64>>, D::Error> {
    d.deserialize_any(Coefficients("den"))
}

/// Longest string in `num`/`den` that is parsed to suggest the array it stands for.
const SUGGEST_MAX_LEN: usize = 200;

/// A `num` or `den` list: a JSON array of numbers (null = absent). A string is answered
/// with what to send instead: the array it stands for when it is a polynomial, or the
/// whole system as an expression.
struct Coefficients(&'static str);

impl Coefficients {
    /// The error for `"den": "s^2+3s+2"`.
    fn text_given(&self, s: &str) -> String {
        let what = self.0;
        let array = (s.len() <= SUGGEST_MAX_LEN)
            .then(|| parse(s, &ParseLimits::default()).ok())
            .flatten()
            .filter(|p| p.delay == 0.0 && p.den.degree() == 0 && p.den.coeffs()[0] != 0.0)
            .map(|p| {
                let d = p.den.coeffs()[0];
                let c: Vec<String> = p
                    .num
                    .coeffs()
                    .iter()
                    .map(|&x| format_sig(x / d, 12))
                    .collect();
                format!("[{}]", c.join(", "))
            });
        let expr = if what == "num" {
            format!("{{\"expr\": \"({s})/(...)\"}}")
        } else {
            format!("{{\"expr\": \"1/({s})\"}}")
        };
        match array {
            Some(a) => format!(
                "{what} is a JSON array of coefficients, highest power first, not a string: send \"{what}\": {a} for \"{s}\", or give the whole system as one expression, e.g. \"system\": {expr}"
            ),
            None => format!(
                "{what} is a JSON array of coefficients, highest power first (e.g. [1, 3, 2] for s^2 + 3 s + 2), not a string; to write the system as text give it as one expression, e.g. \"system\": {expr}"
            ),
        }
    }
}

impl<'de> Visitor<'de> for Coefficients {
    type Value = Option<Vec<f64>>;
    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(
            f,
            "{}: a JSON array of coefficients, highest power first (e.g. [1, 3, 2])",
            self.0
        )
    }
    fn visit_unit<E: de::Error>(self) -> Result<Self::Value, E> {
        Ok(None)
    }
    fn visit_none<E: de::Error>(self) -> Result<Self::Value, E> {
        Ok(None)
    }
    fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_any(self)
    }
    fn visit_str<E: de::Error>(self, s: &str) -> Result<Self::Value, E> {
        Err(E::custom(self.text_given(s)))
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        let mut v = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(1024));
        while let Some(x) = seq.next_element::<f64>()? {
            v.push(x);
        }
        Ok(Some(v))
    }
}

/// A delay in the output: whole samples for discrete systems, seconds for continuous ones.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, utoipa::ToSchema)]
#[serde(untagged)]
pub enum DelayOut {
    /// Discrete: samples.
    Samples(u64),
    /// Continuous: seconds.
    Seconds(f64),
}

impl DelayOut {
    /// As a number.
    pub fn value(self) -> f64 {
        match self {
            DelayOut::Samples(n) => n as f64,
            DelayOut::Seconds(s) => s,
        }
    }
}

/// The full system object of every response.
// (serialised by hand: `impl Serialize` below; the doc line above is the OpenAPI description)
#[derive(Clone, Debug, Deserialize, PartialEq, utoipa::ToSchema)]
pub struct SystemOut {
    /// Numerator (leading zeros trimmed), highest power first.
    pub num: Vec<f64>,
    /// Denominator (monic), highest power first.
    pub den: Vec<f64>,
    /// Sample time (null = continuous).
    pub ts: Option<f64>,
    /// Delay: samples (discrete) or seconds (continuous).
    pub delay: DelayOut,
    /// Zeros sorted by (re, im).
    pub zeros: Vec<Complex>,
    /// Poles sorted by (re, im).
    pub poles: Vec<Complex>,
    /// Gain of the zpk view (`num[0]` of the monic form).
    pub gain: f64,
    /// One-line human text; parses back as an `expr`.
    pub display: String,
}

impl SystemOut {
    /// Appends the JSON of the object: `{"num":[..],"den":[..],"ts":..,"delay":..,
    /// "zeros":[{"re":..,"im":..},..],"poles":[..],"gain":..,"display":".."}`, as serde_json
    /// writes the derived encoding.
    pub fn write_json(&self, out: &mut JsonText) {
        // every field, by name: a new field fails to compile here until it is written
        let SystemOut {
            num,
            den,
            ts,
            delay,
            zeros,
            poles,
            gain,
            display,
        } = self;
        out.literal("{\"num\":");
        out.f64_array(num);
        out.literal(",\"den\":");
        out.f64_array(den);
        out.literal(",\"ts\":");
        out.opt_f64(*ts);
        out.literal(",\"delay\":");
        match *delay {
            DelayOut::Samples(n) => out.u64(n),
            DelayOut::Seconds(s) => out.f64(s),
        }
        out.literal(",\"zeros\":");
        write_complex_array(out, zeros);
        out.literal(",\"poles\":");
        write_complex_array(out, poles);
        out.literal(",\"gain\":");
        out.f64(*gain);
        out.literal(",\"display\":");
        out.string(display);
        out.literal("}");
    }

    /// About the length of [`SystemOut::write_json`]'s text (numbers at 20 bytes).
    fn json_len_hint(&self) -> usize {
        let roots = self.zeros.len() + self.poles.len();
        let numbers = self.num.len() + self.den.len() + 2 * roots;
        100 + 20 * numbers + 14 * roots + self.display.len()
    }
}

impl Serialize for SystemOut {
    /// The bytes of the derived encoding (the fields in declaration order) assembled by
    /// [`SystemOut::write_json`], without serde_json's per-key escaping ([`super::raw_json`]).
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut text = JsonText::with_capacity(self.json_len_hint());
        self.write_json(&mut text);
        text.serialize(s)
    }
}

/// Appends `zs` as serde_json writes a `[Complex]` (`[{"re":..,"im":..},..]`).
fn write_complex_array(out: &mut JsonText, zs: &[Complex]) {
    out.literal("[");
    for (i, z) in zs.iter().enumerate() {
        out.literal(if i > 0 { ",{\"re\":" } else { "{\"re\":" });
        out.f64(z.re);
        out.literal(",\"im\":");
        out.f64(z.im);
        out.literal("}");
    }
    out.literal("]");
}

/// Builds the output object of a system.
pub fn system_out(tf: &Tf) -> Result<SystemOut, CoreError> {
    let mut zeros = tf.zeros()?;
    let mut poles = tf.poles()?;
    crate::core::roots::sort_roots(&mut zeros);
    crate::core::roots::sort_roots(&mut poles);
    let delay = if tf.timebase().is_discrete() {
        DelayOut::Samples(tf.delay_samples() as u64)
    } else {
        DelayOut::Seconds(tf.delay())
    };
    Ok(SystemOut {
        num: tf.num().coeffs().to_vec(),
        den: tf.den().coeffs().to_vec(),
        ts: tf.ts(),
        delay,
        zeros: zeros.into_iter().map(Complex::from).collect(),
        poles: poles.into_iter().map(Complex::from).collect(),
        gain: tf.gain(),
        display: display(tf),
    })
}

/// The pointer of member `leaf` under `ptr` (`{ptr}/{leaf}`, without the formatting
/// machinery: every system a request carries makes four of them).
fn join(ptr: &str, leaf: &str) -> String {
    let mut s = String::with_capacity(ptr.len() + 1 + leaf.len());
    s.push_str(ptr);
    s.push('/');
    s.push_str(leaf);
    s
}

/// A JSON pointer as the checks take it: text (`&str`, `&String`) or a [`Member`], made
/// into a `String` only when an error names it.
pub trait Pointer: Copy + std::fmt::Display + Into<String> {}

impl<T: Copy + std::fmt::Display + Into<String>> Pointer for T {}

/// The pointer `parent/leaf`, joined only when an error names it: a valid system (the
/// common case) builds none of its members' pointers (four allocations per system were
/// ~2 % of a c2d item in `pulso batch`).
#[derive(Clone, Copy, Debug)]
pub struct Member<'a>(pub &'a str, pub &'static str);

impl std::fmt::Display for Member<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "{}/{}", self.0, self.1)
    }
}

impl From<Member<'_>> for String {
    fn from(m: Member<'_>) -> String {
        join(m.0, m.1)
    }
}

fn finite_vec(v: &[f64], ptr: impl Pointer, what: &str) -> Result<(), ApiError> {
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(ApiError::invalid(
            format!("{ptr}/{i}"),
            format!("{what} coefficients must be finite numbers"),
        ));
    }
    Ok(())
}

fn check_order(n: usize, ptr: impl Pointer, what: &str, limits: &Limits) -> Result<(), ApiError> {
    if n > limits.max_order {
        return Err(ApiError::invalid(
            ptr,
            format!(
                "{what} has order {n}, above the limit of {} (configurable: max_order)",
                limits.max_order
            ),
        ));
    }
    Ok(())
}

fn vec_of(v: &VecOrRows, ptr: &str, want_rows: bool, n: usize) -> Result<Vec<f64>, ApiError> {
    let flat: Vec<f64> = match v {
        VecOrRows::Flat(x) => x.clone(),
        VecOrRows::Rows(rows) => {
            if want_rows {
                // n×1: every row has one element
                if let Some(i) = rows.iter().position(|r| r.len() != 1) {
                    return Err(ApiError::invalid(
                        format!("{ptr}/{i}"),
                        "b is n×1: every row holds one number",
                    ));
                }
                rows.iter().map(|r| r[0]).collect()
            } else {
                if rows.len() != 1 {
                    return Err(ApiError::invalid(ptr, "c is 1×n: one row of n numbers"));
                }
                rows[0].clone()
            }
        }
    };
    if flat.len() != n {
        return Err(ApiError::invalid(
            ptr,
            format!(
                "expected {n} entries to match a ({n}×{n}), got {}",
                flat.len()
            ),
        ));
    }
    finite_vec(&flat, ptr, "state-space")?;
    Ok(flat)
}

fn complex_list(v: &[Complex], ptr: &str) -> Result<Vec<C64>, ApiError> {
    for (i, z) in v.iter().enumerate() {
        if !z.re.is_finite() || !z.im.is_finite() {
            return Err(ApiError::invalid(
                format!("{ptr}/{i}"),
                "re and im must be finite numbers",
            ));
        }
    }
    Ok(v.iter().map(|&z| z.into()).collect())
}

/// The timebase a request's `ts` names (null/absent = continuous).
pub fn timebase_of(ts: Option<f64>, ptr: impl Pointer) -> Result<Timebase, ApiError> {
    match ts {
        None => Ok(Timebase::Continuous),
        Some(t) => SampleTime::new(t).map(Timebase::Discrete).ok_or_else(|| {
            ApiError::invalid(ptr, format!("ts must be a sample time > 0 in seconds (got {t}); omit it or send null for a continuous system"))
        }),
    }
}

/// A sample time that must be present and > 0 (over gRPC an unset `ts` reads as 0, so 0
/// has the message of a missing one).
pub fn sample_time(ts: f64, ptr: &str) -> Result<SampleTime, ApiError> {
    SampleTime::new(ts).ok_or_else(|| ApiError::invalid(ptr, sample_time_message(ptr, Some(ts))))
}

/// The one message of a required sample time that is missing (`got` None), 0 or not > 0,
/// for the member at pointer `ptr` (named by its last token).
pub fn sample_time_message(ptr: &str, got: Option<f64>) -> String {
    let name = ptr.rsplit('/').next().unwrap_or(ptr);
    let accepted = format!("the sample time in seconds, a number > 0 (e.g. \"{name}\": 0.1)");
    match got {
        None => format!("{name} is missing; give {accepted}"),
        Some(0.0) => format!("{name} is missing or 0; give {accepted}"),
        Some(t) => format!("{name} must be {accepted}; got {}", format_sig(t, 6)),
    }
}

/// Validates a `system` object found at JSON pointer `ptr` and builds the core model.
pub fn build_system(spec: &SystemSpec, ptr: &str, limits: &Limits) -> Result<Tf, ApiError> {
    build(spec, ptr, limits, None)
}

/// What an operation that takes only continuous systems says of a discrete one.
#[derive(Clone, Copy, Debug)]
pub struct ContinuousOnly<'a> {
    /// The operation's name, e.g. `c2d`.
    pub op: &'a str,
    /// Where the sample time goes instead, e.g. `/ts`.
    pub ts_home: &'a str,
}

/// [`build_system`] for an operation that takes a continuous G(s): a discrete system (a
/// `ts`, or an expression in z) is named as the problem first, with where `ts` goes.
pub fn build_continuous(
    spec: &SystemSpec,
    ptr: &str,
    limits: &Limits,
    want: ContinuousOnly,
) -> Result<Tf, ApiError> {
    let g = build(spec, ptr, limits, Some(want))?;
    if g.timebase().is_discrete() {
        return Err(continuous_only_ts(ptr, want));
    }
    Ok(g)
}

fn continuous_only_ts(ptr: &str, want: ContinuousOnly) -> ApiError {
    ApiError::invalid(
        format!("{ptr}/ts"),
        format!(
            "{} takes a continuous system G(s): leave {ptr}/ts out; the sample time goes in {}",
            want.op, want.ts_home
        ),
    )
}

fn build(
    spec: &SystemSpec,
    ptr: &str,
    limits: &Limits,
    continuous: Option<ContinuousOnly>,
) -> Result<Tf, ApiError> {
    let has_tf = spec.num.is_some() || spec.den.is_some();
    let has_zpk = spec.zeros.is_some() || spec.poles.is_some() || spec.gain.is_some();
    let has_ss = spec.a.is_some() || spec.b.is_some() || spec.c.is_some() || spec.d.is_some();
    let has_expr = spec.expr.is_some();
    // a returned system object: num/den plus the zpk view
    let returned_object = spec.num.is_some()
        && spec.den.is_some()
        && spec.zeros.is_some()
        && spec.poles.is_some()
        && spec.gain.is_some()
        && !has_ss
        && !has_expr;
    let forms = [has_tf, has_zpk && !returned_object, has_ss, has_expr]
        .iter()
        .filter(|&&x| x)
        .count();
    if forms == 0 {
        return Err(ApiError::invalid(
            ptr,
            "give the system in one form: num and den, zeros/poles/gain, a/b/c/d, or expr",
        ));
    }
    if forms > 1 {
        return Err(ApiError::invalid(
            ptr,
            "the system mixes forms; give exactly one of: num and den, zeros/poles/gain, a/b/c/d, or expr",
        ));
    }
    let ts_ptr = Member(ptr, "ts");
    let delay_ptr = Member(ptr, "delay");
    let mut tb = timebase_of(spec.ts, ts_ptr)?;
    let mut delay = spec.delay.unwrap_or(0.0);
    if !delay.is_finite() || delay < 0.0 {
        return Err(ApiError::invalid(
            delay_ptr,
            format!("the delay must be a number >= 0 (got {delay})"),
        ));
    }
    let map_core = |e: CoreError| ApiError::from_core(e, |_| ptr.to_string(), ptr);
    let tf = if has_tf {
        let num_ptr = Member(ptr, "num");
        let den_ptr = Member(ptr, "den");
        let num = spec
            .num
            .as_ref()
            .ok_or_else(|| ApiError::invalid(num_ptr, "num is missing (den is given)"))?;
        let den = spec
            .den
            .as_ref()
            .ok_or_else(|| ApiError::invalid(den_ptr, "den is missing (num is given)"))?;
        if num.is_empty() {
            return Err(ApiError::invalid(
                num_ptr,
                "num is empty; give at least one coefficient, highest power first",
            ));
        }
        if den.is_empty() {
            return Err(ApiError::invalid(
                den_ptr,
                "den is empty; give at least one coefficient, highest power first",
            ));
        }
        finite_vec(num, num_ptr, "numerator")?;
        finite_vec(den, den_ptr, "denominator")?;
        let nump = Poly::new(num.clone());
        let denp = Poly::new(den.clone());
        if denp.is_zero() {
            return Err(ApiError::invalid(
                den_ptr,
                "the denominator is all zeros; give at least one non-zero coefficient",
            ));
        }
        check_order(denp.degree(), den_ptr, "the denominator", limits)?;
        check_order(nump.degree(), num_ptr, "the numerator", limits)?;
        check_delay(tb, delay, delay_ptr, limits)?;
        let (poles, zeros) = if returned_object {
            let p = spec
                .poles
                .as_deref()
                .map(|v| complex_list(v, &format!("{ptr}/poles")))
                .transpose()?;
            let z = spec
                .zeros
                .as_deref()
                .map(|v| complex_list(v, &format!("{ptr}/zeros")))
                .transpose()?;
            (p, z)
        } else {
            (None, None)
        };
        Tf::with_roots(nump, denp, tb, delay, poles, zeros).map_err(map_core)?
    } else if has_zpk {
        let zeros = spec.zeros.as_deref().unwrap_or(&[]);
        let poles = spec.poles.as_deref().unwrap_or(&[]);
        let gain = spec.gain.ok_or_else(|| {
            ApiError::invalid(format!("{ptr}/gain"), "gain is missing (zeros/poles given)")
        })?;
        if !gain.is_finite() {
            return Err(ApiError::invalid(
                format!("{ptr}/gain"),
                "the gain must be a finite number",
            ));
        }
        check_order(
            poles.len(),
            &format!("{ptr}/poles"),
            "the pole list",
            limits,
        )?;
        check_order(
            zeros.len(),
            &format!("{ptr}/zeros"),
            "the zero list",
            limits,
        )?;
        let z = complex_list(zeros, &format!("{ptr}/zeros"))?;
        let p = complex_list(poles, &format!("{ptr}/poles"))?;
        check_delay(tb, delay, delay_ptr, limits)?;
        let zpk = Zpk::new(z, p, gain).map_err(map_core)?;
        zpk_to_tf(&zpk, tb, delay).map_err(map_core)?
    } else if has_ss {
        let ss = parse_ss(spec, ptr, limits)?;
        check_delay(tb, delay, delay_ptr, limits)?;
        ss_to_tf(&ss, tb, delay).map_err(map_core)?
    } else {
        let expr_ptr = format!("{ptr}/expr");
        let src = spec.expr.as_deref().unwrap_or_default();
        let pl = ParseLimits {
            max_len: limits.max_expr_len,
            max_depth: limits.max_expr_depth,
            max_degree: limits.max_order,
            max_delay_samples: limits.max_delay_samples,
        };
        let parsed = parse(src, &pl)
            .map_err(|e| ApiError::invalid(&expr_ptr, format!("{} in the expression", e)))?;
        match (parsed.var, tb, continuous) {
            (Some('z'), _, Some(want)) => {
                return Err(ApiError::invalid(
                    &expr_ptr,
                    format!(
                        "{} takes a continuous system G(s), but this expression is in z (a discrete system); write it in s, and give the sample time in {}",
                        want.op, want.ts_home
                    ),
                ));
            }
            (Some('s'), Timebase::Discrete(_), Some(want)) => {
                return Err(continuous_only_ts(ptr, want));
            }
            (Some('z'), Timebase::Continuous, None) => {
                return Err(ApiError::invalid(
                    ts_ptr,
                    "the expression is in z (discrete) but ts is missing; give the sample time ts > 0",
                ));
            }
            (Some('s'), Timebase::Discrete(_), None) => {
                return Err(ApiError::invalid(
                    ts_ptr,
                    "the expression is in s (continuous) but ts is given; omit ts, or write the system in z",
                ));
            }
            _ => {}
        }
        if parsed.var.is_none() && tb.is_discrete() {
            tb = timebase_of(spec.ts, ts_ptr)?;
        }
        delay += parsed.delay;
        check_delay(tb, delay, delay_ptr, limits)?;
        Tf::new(parsed.num, parsed.den, tb, delay)
            .map_err(|e| ApiError::from_core(e, |_| expr_ptr.clone(), &expr_ptr))?
    };
    Ok(tf)
}

/// The state-space matrices of a system given as `a`, `b`, `c` (and `d`), validated.
fn parse_ss(spec: &SystemSpec, ptr: &str, limits: &Limits) -> Result<Ss, ApiError> {
    let a = spec
        .a
        .as_ref()
        .ok_or_else(|| ApiError::invalid(format!("{ptr}/a"), "a is missing"))?;
    let n = a.len();
    check_order(n, &format!("{ptr}/a"), "the state matrix", limits)?;
    if let Some(i) = a.iter().position(|r| r.len() != n) {
        return Err(ApiError::invalid(
            format!("{ptr}/a/{i}"),
            format!(
                "a must be square: row {i} has {} entries, expected {n}",
                a[i].len()
            ),
        ));
    }
    for (i, row) in a.iter().enumerate() {
        finite_vec(row, &format!("{ptr}/a/{i}"), "state-space")?;
    }
    let b = spec
        .b
        .as_ref()
        .ok_or_else(|| ApiError::invalid(format!("{ptr}/b"), "b is missing"))?;
    let c = spec
        .c
        .as_ref()
        .ok_or_else(|| ApiError::invalid(format!("{ptr}/c"), "c is missing"))?;
    let b = vec_of(b, &format!("{ptr}/b"), true, n)?;
    let c = vec_of(c, &format!("{ptr}/c"), false, n)?;
    let d = match &spec.d {
        None => 0.0,
        Some(ScalarOrRows::Scalar(x)) => *x,
        Some(ScalarOrRows::Rows(v)) => {
            let f = vec_of(v, &format!("{ptr}/d"), true, 1)?;
            f[0]
        }
    };
    if !d.is_finite() {
        return Err(ApiError::invalid(
            format!("{ptr}/d"),
            "d must be a finite number",
        ));
    }
    let mut am = Mat::zeros(n, n);
    for i in 0..n {
        for j in 0..n {
            am[(i, j)] = a[i][j];
        }
    }
    let ss = Ss {
        a: am,
        b: Vector::from_vec(b),
        c: Vector::from_vec(c),
        d,
    };
    Ok(ss)
}

/// The realisation of a system given in state-space form (`a`, `b`, `c`, `d`), None for
/// the other forms: what a `state` initial condition refers to.
pub fn build_state_space(
    spec: &SystemSpec,
    ptr: &str,
    limits: &Limits,
) -> Result<Option<Ss>, ApiError> {
    if spec.a.is_none() && spec.b.is_none() && spec.c.is_none() && spec.d.is_none() {
        return Ok(None);
    }
    parse_ss(spec, ptr, limits).map(Some)
}

fn check_delay(
    tb: Timebase,
    delay: f64,
    ptr: impl Pointer,
    limits: &Limits,
) -> Result<(), ApiError> {
    if tb.is_discrete() {
        if delay.fract() != 0.0 {
            return Err(ApiError::invalid(
                ptr,
                format!("a discrete delay is a whole number of samples N (z^-N), got {delay}"),
            ));
        }
        if delay > limits.max_delay_samples as f64 {
            return Err(ApiError::invalid(
                ptr,
                format!(
                    "the delay {delay} samples is above the limit of {} (configurable: max_delay_samples)",
                    limits.max_delay_samples
                ),
            ));
        }
    } else if delay > 1e9 {
        return Err(ApiError::invalid(
            ptr,
            format!("the delay {delay} s is absurdly large"),
        ));
    }
    Ok(())
}

/// A request's optional system found at `ptr` (None when absent).
pub fn build_optional(
    spec: Option<&SystemSpec>,
    ptr: &str,
    limits: &Limits,
) -> Result<Option<Tf>, ApiError> {
    spec.map(|s| build_system(s, ptr, limits)).transpose()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::api::decode_value;
    use serde_json::json;

    /// [`SystemOut`]'s fields under serde's derived encoding: the reference of the hand-written
    /// one.
    #[derive(Serialize)]
    struct DerivedSystemOut<'a> {
        num: &'a [f64],
        den: &'a [f64],
        ts: Option<f64>,
        delay: DelayOut,
        zeros: &'a [Complex],
        poles: &'a [Complex],
        gain: f64,
        display: &'a str,
    }

    fn derived(o: &SystemOut) -> DerivedSystemOut<'_> {
        DerivedSystemOut {
            num: &o.num,
            den: &o.den,
            ts: o.ts,
            delay: o.delay,
            zeros: &o.zeros,
            poles: &o.poles,
            gain: o.gain,
            display: &o.display,
        }
    }

    fn assert_encoded_as_derived(o: &SystemOut) {
        let want = serde_json::to_string(&derived(o)).unwrap();
        assert_eq!(serde_json::to_string(o).unwrap(), want);
        // inside other values, through pulso's writer, and into a `Value`
        #[derive(Serialize)]
        struct Outer<'a, T> {
            system: T,
            list: [T; 2],
            after: &'a str,
        }
        let mut got = Vec::new();
        crate::api::json_out::write_json(
            &mut got,
            &Outer {
                system: o,
                list: [o, o],
                after: "x",
            },
        )
        .unwrap();
        let d = derived(o);
        let want_outer = serde_json::to_string(&Outer {
            system: &d,
            list: [&d, &d],
            after: "x",
        })
        .unwrap();
        assert_eq!(String::from_utf8(got).unwrap(), want_outer);
        assert_eq!(
            serde_json::to_value(o).unwrap(),
            serde_json::to_value(derived(o)).unwrap()
        );
    }

    #[test]
    fn the_system_object_is_written_as_the_derived_encoding() {
        let specials = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            1e300,
            -5e-324,
            1e16,
            123456.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        struct Rng(u64);
        impl Rng {
            fn next(&mut self) -> u64 {
                self.0 ^= self.0 << 13;
                self.0 ^= self.0 >> 7;
                self.0 ^= self.0 << 17;
                self.0
            }
            /// A special value one time in five, else a random mantissa at 1e-20..1e20.
            fn number(&mut self, specials: &[f64]) -> f64 {
                let r = self.next();
                if r.is_multiple_of(5) {
                    specials[(r >> 8) as usize % specials.len()]
                } else {
                    let m = (r >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                    m * 10f64.powi(((r >> 3) % 40) as i32 - 20)
                }
            }
            fn numbers(&mut self, min: usize, specials: &[f64]) -> Vec<f64> {
                let n = min + (self.next() % 5) as usize;
                (0..n).map(|_| self.number(specials)).collect()
            }
            fn complexes(&mut self, specials: &[f64]) -> Vec<Complex> {
                let n = (self.next() % 5) as usize;
                (0..n)
                    .map(|_| Complex {
                        re: self.number(specials),
                        im: self.number(specials),
                    })
                    .collect()
            }
        }
        let mut rng = Rng(0x2545_f491_4f6c_dd1d);
        let displays = [
            "",
            "(0.07462 z - 0.09162) / (z^2 - 1.571 z + 0.7408)",
            "e^(-0.5 s) 2 / (s + 1)",
            "q\"b\\s/\n\t\u{1}\u{7f}é€😀",
        ];
        for case in 0..400 {
            let o = SystemOut {
                num: rng.numbers(0, &specials),
                den: rng.numbers(1, &specials),
                ts: if case % 3 == 0 {
                    None
                } else {
                    Some(rng.number(&specials))
                },
                delay: if case % 2 == 0 {
                    DelayOut::Samples(rng.next() % 1000)
                } else {
                    DelayOut::Seconds(rng.number(&specials))
                },
                zeros: rng.complexes(&specials),
                poles: rng.complexes(&specials),
                gain: rng.number(&specials),
                display: displays[case % displays.len()].to_string(),
            };
            assert_encoded_as_derived(&o);
        }
        // real systems: a discrete one (delay in samples) and a continuous one with a delay
        let tf = Tf::new(
            Poly::new(vec![0.07462343352233503, -0.09161657903736814]),
            Poly::new(vec![1.0, -1.570886765531387, 0.7408182206817179]),
            Timebase::Discrete(SampleTime::new(0.1).unwrap()),
            2.0,
        )
        .unwrap();
        assert_encoded_as_derived(&system_out(&tf).unwrap());
        let tf = Tf::new(
            Poly::new(vec![2.0]),
            Poly::new(vec![1.0, 3.0, 2.0]),
            Timebase::Continuous,
            0.25,
        )
        .unwrap();
        let o = system_out(&tf).unwrap();
        assert_encoded_as_derived(&o);
        // (the bytes of `analyze` for this system before the encoding was hand-written)
        assert_eq!(
            serde_json::to_string(&o).unwrap(),
            r#"{"num":[2.0],"den":[1.0,3.0,2.0],"ts":null,"delay":0.25,"zeros":[],"poles":[{"re":-2.0,"im":0.0},{"re":-1.0,"im":0.0}],"gain":2.0,"display":"exp(-0.25*s) * 2 / (s^2 + 3 s + 2)"}"#
        );
    }

    #[test]
    fn a_bare_string_is_an_expression() {
        let s: SystemSpec = decode_value(json!("5/(s+3)^2")).unwrap();
        assert_eq!(s.expr.as_deref(), Some("5/(s+3)^2"));
        assert_eq!(s.num, None);
        // the object form is unchanged, and serialises as an object
        let o: SystemSpec = decode_value(json!({"num": [1], "den": [1, 2], "ts": null})).unwrap();
        assert_eq!(o.den, Some(vec![1.0, 2.0]));
        assert_eq!(o.ts, None);
        assert_eq!(
            serde_json::to_value(&o).unwrap(),
            json!({"num": [1.0], "den": [1.0, 2.0]})
        );
    }

    #[test]
    fn other_types_say_the_forms() {
        let e = decode_value::<SystemSpec>(json!(5)).unwrap_err();
        assert!(e.message.contains("expression string"), "{}", e.message);
        assert!(!e.message.contains("SystemSpec"), "{}", e.message);
        let e = decode_value::<SystemSpec>(json!({"num": [1], "dem": [1]})).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("/dem"));
        assert!(e.message.contains("unknown field"), "{}", e.message);
    }

    #[test]
    fn a_polynomial_string_suggests_its_array() {
        let e = decode_value::<SystemSpec>(json!({"num": [1], "den": "s^2+3s+2"})).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("/den"));
        assert!(e.message.contains("\"den\": [1, 3, 2]"), "{}", e.message);
        assert!(
            e.message.contains(r#"{"expr": "1/(s^2+3s+2)"}"#),
            "{}",
            e.message
        );
        // a scaled polynomial: 2 s + 1 over 2 is [1, 0.5]
        let e = decode_value::<SystemSpec>(json!({"num": "(2*s+1)/2", "den": [1, 1]})).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("/num"));
        assert!(e.message.contains("\"num\": [1, 0.5]"), "{}", e.message);
        // not a polynomial: only the expression form is offered
        let e = decode_value::<SystemSpec>(json!({"num": [1], "den": "1/(s+1)"})).unwrap_err();
        assert!(e.message.contains("JSON array"), "{}", e.message);
        assert!(!e.message.contains("send"), "{}", e.message);
        // elements still name their index
        let e = decode_value::<SystemSpec>(json!({"num": [1, "x"], "den": [1]})).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("/num/1"));
    }
}
