//! Who may call, and how much: optional API keys and per-client token buckets, shared by
//! the HTTP and gRPC doors.
//!
//! * Keys (off unless a keys file is given): each line of the file is `label:hex-sha256`
//!   (the SHA-256 of the key, never the key itself; `#` comments and blank lines skipped).
//!   A caller sends `Authorization: Bearer <key>`; pulso hashes it and compares the hash
//!   with every stored one in constant time. The label, not the key, names the caller in
//!   spans, metrics and job ownership. Keys are never logged.
//! * Rate limits (off unless configured): a token bucket per caller (the key's label, or
//!   the client address when keys are off) for requests, and one for batch and job items;
//!   beyond them 429 / RESOURCE_EXHAUSTED with `Retry-After`.

use std::collections::HashMap;
use std::net::IpAddr;
use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

use sha2::{Digest, Sha256};

use crate::error::{ApiError, ErrorKind};

/// The identity of a caller: the key's label, or "" without keys.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Caller {
    /// The key's label ("" when keys are off).
    pub label: String,
    /// The rate-limit bucket: the label, or the client address when keys are off.
    pub bucket: String,
}

impl Caller {
    /// The metrics/span name of the caller ("-" when anonymous).
    pub fn metric_label(&self) -> &str {
        if self.label.is_empty() {
            "-"
        } else {
            &self.label
        }
    }
}

/// The stored keys.
#[derive(Clone, Debug)]
pub struct ApiKeys {
    entries: Vec<(String, [u8; 32])>,
}

impl ApiKeys {
    /// Parses a keys file (`label:hex-sha256` per line).
    pub fn parse(text: &str) -> Result<ApiKeys, String> {
        let mut entries = Vec::new();
        for (n, raw) in text.lines().enumerate() {
            let line = raw.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let (label, hex) = line
                .split_once(':')
                .ok_or_else(|| format!("line {}: expected label:hex-sha256", n + 1))?;
            let label = label.trim();
            if label.is_empty()
                || label.len() > 64
                || !label
                    .bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b"-_.".contains(&b))
            {
                return Err(format!(
                    "line {}: a label is 1 to 64 of A-Z a-z 0-9 - _ .",
                    n + 1
                ));
            }
            let hash = decode_hex32(hex.trim())
                .ok_or_else(|| format!("line {}: the hash must be 64 hex digits", n + 1))?;
            if entries.iter().any(|(l, _)| l == label) {
                return Err(format!("line {}: the label '{label}' appears twice", n + 1));
            }
            entries.push((label.to_string(), hash));
        }
        if entries.is_empty() {
            return Err("the keys file holds no key".into());
        }
        Ok(ApiKeys { entries })
    }

    /// Reads a keys file.
    pub fn load(path: &Path) -> Result<ApiKeys, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read the keys file {}: {e}", path.display()))?;
        Self::parse(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// The label of `key`, comparing its hash with every stored hash in constant time
    /// (the loop never exits early, so the time does not depend on which entry matches).
    pub fn label_of(&self, key: &str) -> Option<&str> {
        let h: [u8; 32] = Sha256::digest(key.as_bytes()).into();
        let mut found = None;
        for (label, stored) in &self.entries {
            let diff = stored.iter().zip(&h).fold(0u8, |acc, (a, b)| acc | (a ^ b));
            if diff == 0 {
                found = Some(label.as_str());
            }
        }
        found
    }

    /// Number of keys.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Never true for a loaded file.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

fn decode_hex32(s: &str) -> Option<[u8; 32]> {
    if s.len() != 64 {
        return None;
    }
    let mut out = [0u8; 32];
    for (i, byte) in out.iter_mut().enumerate() {
        *byte = u8::from_str_radix(s.get(2 * i..2 * i + 2)?, 16).ok()?;
    }
    Some(out)
}

/// SHA-256 of a key, in hex (the form the keys file stores).
pub fn hash_key(key: &str) -> String {
    Sha256::digest(key.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// A new random key: 256 bits from the OS generator (two UUIDv4s), hex.
pub fn new_key() -> String {
    format!(
        "pk_{}{}",
        uuid::Uuid::new_v4().simple(),
        uuid::Uuid::new_v4().simple()
    )
}

#[derive(Clone, Copy, Debug)]
struct Bucket {
    tokens: f64,
    last: Instant,
}

/// Token buckets per caller: `rate` tokens per second up to `burst`.
#[derive(Debug)]
pub struct RateLimiter {
    rate: f64,
    burst: f64,
    buckets: Mutex<HashMap<String, Bucket>>,
}

/// Buckets kept before full (idle) ones are forgotten.
const MAX_BUCKETS: usize = 100_000;

impl RateLimiter {
    /// A limiter of `rate` per second with bursts up to `burst` (>= 1).
    pub fn new(rate: f64, burst: f64) -> RateLimiter {
        RateLimiter {
            rate,
            burst: burst.max(1.0),
            buckets: Mutex::new(HashMap::new()),
        }
    }

    /// Takes `cost` tokens from `who`'s bucket, or says in how many seconds they will be
    /// there (`None`: never, the cost exceeds the burst).
    pub fn take(&self, who: &str, cost: f64, now: Instant) -> Result<(), Option<f64>> {
        if cost > self.burst {
            return Err(None);
        }
        let mut map = self.buckets.lock().unwrap_or_else(|p| p.into_inner());
        if map.len() >= MAX_BUCKETS && !map.contains_key(who) {
            let (rate, burst) = (self.rate, self.burst);
            map.retain(|_, b| {
                b.tokens + rate * now.saturating_duration_since(b.last).as_secs_f64() < burst
            });
        }
        let b = map.entry(who.to_string()).or_insert(Bucket {
            tokens: self.burst,
            last: now,
        });
        let dt = now.saturating_duration_since(b.last).as_secs_f64();
        b.tokens = (b.tokens + self.rate * dt).min(self.burst);
        b.last = now;
        if b.tokens >= cost {
            b.tokens -= cost;
            Ok(())
        } else {
            Err(Some((cost - b.tokens) / self.rate))
        }
    }
}

/// Settings of [`Access`].
#[derive(Clone, Debug, Default)]
pub struct AccessConfig {
    /// The keys (None: no authentication).
    pub keys: Option<ApiKeys>,
    /// With keys on: `/metrics` needs the key of this label (None: `/metrics` stays open).
    pub metrics_label: Option<String>,
    /// Requests per second per caller, and the burst (0: no limit).
    pub requests_per_second: f64,
    /// Burst of requests.
    pub request_burst: f64,
    /// Batch and job items per second per caller, and the burst (0: no limit).
    pub items_per_second: f64,
    /// Burst of items.
    pub item_burst: f64,
}

/// The access policy of the process.
#[derive(Debug, Default)]
pub struct Access {
    keys: Option<ApiKeys>,
    metrics_label: Option<String>,
    requests: Option<RateLimiter>,
    items: Option<RateLimiter>,
}

fn unauthenticated(msg: &str) -> ApiError {
    ApiError::new(ErrorKind::Unauthenticated, msg)
}

fn limited(what: &str, retry: Option<f64>) -> ApiError {
    match retry {
        Some(s) => ApiError::new(
            ErrorKind::ResourceExhausted,
            format!("rate limit: too many {what} from this client; retry after the indicated time"),
        )
        .retry_after(s.ceil().max(1.0) as u64),
        None => ApiError::new(
            ErrorKind::ResourceExhausted,
            format!("this request has more {what} than the per-client burst allows; split it"),
        ),
    }
}

impl Access {
    /// The policy of `cfg`.
    pub fn new(cfg: AccessConfig) -> Access {
        let limiter = |rate: f64, burst: f64| {
            (rate > 0.0).then(|| RateLimiter::new(rate, if burst > 0.0 { burst } else { rate }))
        };
        Access {
            keys: cfg.keys,
            metrics_label: cfg.metrics_label,
            requests: limiter(cfg.requests_per_second, cfg.request_burst),
            items: limiter(cfg.items_per_second, cfg.item_burst),
        }
    }

    /// True when keys are required.
    pub fn keys_required(&self) -> bool {
        self.keys.is_some()
    }

    /// Whether [`Access::authenticate`] reads the client's address: without API keys, when
    /// a rate limit names its buckets by address.
    pub fn reads_peer(&self) -> bool {
        self.keys.is_none() && (self.requests.is_some() || self.items.is_some())
    }

    /// The caller of a request with this `Authorization` value, from `peer`.
    pub fn authenticate(
        &self,
        authorization: Option<&str>,
        peer: Option<IpAddr>,
    ) -> Result<Caller, ApiError> {
        let Some(keys) = &self.keys else {
            // the address is the bucket's name only when a rate limit reads it (formatting
            // it per request was measurable under load)
            return Ok(Caller {
                label: String::new(),
                bucket: match peer {
                    Some(p) if self.reads_peer() => p.to_string(),
                    _ => String::new(),
                },
            });
        };
        let Some(value) = authorization else {
            return Err(unauthenticated(
                "this server needs an API key: send Authorization: Bearer <key>",
            ));
        };
        let key = value
            .strip_prefix("Bearer ")
            .or_else(|| value.strip_prefix("bearer "))
            .map(str::trim)
            .ok_or_else(|| unauthenticated("the Authorization header must be 'Bearer <key>'"))?;
        match keys.label_of(key) {
            Some(label) => Ok(Caller {
                label: label.to_string(),
                bucket: label.to_string(),
            }),
            None => Err(unauthenticated("the API key is not valid")),
        }
    }

    /// Whether `/metrics` may be read with this `Authorization` value.
    pub fn metrics_allowed(&self, authorization: Option<&str>) -> Result<(), ApiError> {
        match (&self.keys, &self.metrics_label) {
            (Some(_), Some(want)) => {
                let c = self.authenticate(authorization, None)?;
                if &c.label == want {
                    Ok(())
                } else {
                    Err(unauthenticated("/metrics needs the metrics key"))
                }
            }
            _ => Ok(()),
        }
    }

    /// Counts one request of `caller` against its bucket.
    pub fn admit_request(&self, caller: &Caller) -> Result<(), ApiError> {
        match &self.requests {
            Some(l) => l
                .take(&caller.bucket, 1.0, Instant::now())
                .map_err(|r| limited("requests", r)),
            None => Ok(()),
        }
    }

    /// Counts `n` batch or job items of `caller` against its bucket.
    pub fn admit_items(&self, caller: &Caller, n: u64) -> Result<(), ApiError> {
        match &self.items {
            Some(l) => l
                .take(&caller.bucket, n as f64, Instant::now())
                .map_err(|r| limited("items", r)),
            None => Ok(()),
        }
    }

    /// Waits until `n` items of `caller` fit its item budget (a stream slows to its rate
    /// limit): a refusal with a retry time sleeps that long, at least 1 s and at most
    /// [`MAX_ITEM_WAIT_SECS`] at a time, and tries again; a refusal without one (`n` is
    /// more than the bucket ever holds) is the error.
    pub async fn wait_for_items(&self, caller: &Caller, n: u64) -> Result<(), ApiError> {
        loop {
            match self.admit_items(caller, n) {
                Ok(()) => return Ok(()),
                Err(e) => match e.retry_after {
                    Some(s) => {
                        let secs = s.clamp(1, MAX_ITEM_WAIT_SECS);
                        tokio::time::sleep(std::time::Duration::from_secs(secs)).await;
                    }
                    None => return Err(e),
                },
            }
        }
    }
}

/// Longest single sleep of [`Access::wait_for_items`]: a stream re-checks its budget at
/// least this often, so a raised limit or a refilled bucket is noticed soon.
pub const MAX_ITEM_WAIT_SECS: u64 = 5;

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn keys_file_round_trip() {
        let k = new_key();
        let file = format!(
            "# graders\nalice:{}\n\nbob:{}\n",
            hash_key(&k),
            hash_key("other")
        );
        let keys = ApiKeys::parse(&file).unwrap();
        assert_eq!(keys.len(), 2);
        assert_eq!(keys.label_of(&k), Some("alice"));
        assert_eq!(keys.label_of("other"), Some("bob"));
        assert_eq!(keys.label_of("nope"), None);
        // sha256("abc"), FIPS 180-2 appendix B.1
        assert_eq!(
            hash_key("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert!(ApiKeys::parse("x:123").is_err());
        assert!(ApiKeys::parse("").is_err());
        assert!(ApiKeys::parse(&format!("a b:{}", hash_key("k"))).is_err());
    }

    /// The client's address is read (and so recorded per request) exactly when there are no
    /// keys and a rate limit names its buckets by address.
    #[test]
    fn the_peer_is_read_only_for_address_buckets() {
        let cfg = |keys: bool, rps: f64, items: f64| AccessConfig {
            keys: keys.then(|| ApiKeys::parse(&format!("a:{}", "ab".repeat(32))).unwrap()),
            requests_per_second: rps,
            items_per_second: items,
            ..AccessConfig::default()
        };
        assert!(!Access::new(cfg(false, 0.0, 0.0)).reads_peer());
        assert!(Access::new(cfg(false, 5.0, 0.0)).reads_peer());
        assert!(Access::new(cfg(false, 0.0, 5.0)).reads_peer());
        assert!(!Access::new(cfg(true, 5.0, 5.0)).reads_peer());
        let a = Access::new(cfg(false, 5.0, 0.0));
        let peer = Some("127.0.0.2".parse().unwrap());
        assert_eq!(a.authenticate(None, peer).unwrap().bucket, "127.0.0.2");
        let open = Access::new(cfg(false, 0.0, 0.0));
        assert_eq!(open.authenticate(None, peer).unwrap().bucket, "");
    }

    #[test]
    fn token_bucket_refills_at_its_rate() {
        let l = RateLimiter::new(10.0, 5.0);
        let t0 = Instant::now();
        for _ in 0..5 {
            assert!(l.take("a", 1.0, t0).is_ok());
        }
        let retry = l.take("a", 1.0, t0).unwrap_err().unwrap();
        assert!((retry - 0.1).abs() < 1e-9);
        assert!(
            l.take("b", 1.0, t0).is_ok(),
            "another caller has its own bucket"
        );
        assert!(l.take("a", 1.0, t0 + Duration::from_millis(100)).is_ok());
        assert_eq!(l.take("a", 6.0, t0), Err(None));
    }
}
