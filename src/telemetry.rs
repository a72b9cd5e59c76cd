//! Tracing (`RUST_LOG` filter; `PULSO_LOG_FORMAT=json` for JSON lines; with the `otel`
//! feature, OTLP/gRPC export of the spans when `OTEL_EXPORTER_OTLP_ENDPOINT` is set) and
//! the process-wide Prometheus recorder.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{LazyLock, OnceLock, RwLock};

use metrics::{Counter, Histogram};

use metrics_exporter_prometheus::{Matcher, PrometheusBuilder, PrometheusHandle};
use tracing_subscriber::EnvFilter;

use crate::config::LogFormat;

/// Flushes the exported spans when dropped (at the end of `serve`).
#[must_use = "dropping the guard ends the span export"]
pub struct TracingGuard {
    #[cfg(feature = "otel")]
    provider: Option<opentelemetry_sdk::trace::SdkTracerProvider>,
}

impl Drop for TracingGuard {
    fn drop(&mut self) {
        #[cfg(feature = "otel")]
        if let Some(p) = self.provider.take() {
            let _ = p.shutdown();
        }
    }
}

/// Installs the tracing subscriber (once; later calls do nothing). Call it inside the
/// Tokio runtime: the OTLP exporter's channel lives there.
pub fn init_tracing(format: LogFormat) -> TracingGuard {
    use tracing_subscriber::Layer;
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let fmt_layer = match format {
        LogFormat::Json => tracing_subscriber::fmt::layer()
            .json()
            .flatten_event(true)
            .with_current_span(true)
            .with_writer(std::io::stderr)
            .boxed(),
        // colour codes only on a terminal: a log redirected to a file or a pipe stays plain
        LogFormat::Text => tracing_subscriber::fmt::layer()
            .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
            .with_writer(std::io::stderr)
            .boxed(),
    };
    let registry = tracing_subscriber::registry().with(filter).with(fmt_layer);
    #[cfg(feature = "otel")]
    {
        let (layer, provider) = otel::layer();
        let _ = registry.with(layer).try_init();
        TracingGuard { provider }
    }
    #[cfg(not(feature = "otel"))]
    {
        let _ = registry.try_init();
        TracingGuard {}
    }
}

#[cfg(feature = "otel")]
mod otel {
    use opentelemetry::trace::TracerProvider as _;
    use opentelemetry_sdk::trace::SdkTracerProvider;

    /// The OTLP layer when `OTEL_EXPORTER_OTLP_ENDPOINT` is set (the exporter reads it and
    /// the other standard `OTEL_*` variables), else nothing.
    pub fn layer<S>() -> (
        Option<tracing_opentelemetry::OpenTelemetryLayer<S, opentelemetry_sdk::trace::Tracer>>,
        Option<SdkTracerProvider>,
    )
    where
        S: tracing::Subscriber + for<'a> tracing_subscriber::registry::LookupSpan<'a>,
    {
        if std::env::var_os("OTEL_EXPORTER_OTLP_ENDPOINT").is_none() {
            return (None, None);
        }
        let exporter = match opentelemetry_otlp::SpanExporter::builder()
            .with_tonic()
            .build()
        {
            Ok(e) => e,
            Err(e) => {
                eprintln!("pulso: OTLP export is off: {e}");
                return (None, None);
            }
        };
        let provider = SdkTracerProvider::builder()
            .with_batch_exporter(exporter)
            .with_resource(
                opentelemetry_sdk::Resource::builder()
                    .with_service_name("pulso")
                    .build(),
            )
            .build();
        let tracer = provider.tracer("pulso");
        (
            Some(tracing_opentelemetry::layer().with_tracer(tracer)),
            Some(provider),
        )
    }
}

/// Latency buckets (seconds): 25 µs to 30 s.
const BUCKETS: &[f64] = &[
    25e-6, 50e-6, 100e-6, 250e-6, 500e-6, 1e-3, 2.5e-3, 5e-3, 10e-3, 25e-3, 50e-3, 0.1, 0.25, 0.5,
    1.0, 2.5, 5.0, 10.0, 30.0,
];

/// The process-wide Prometheus recorder (installed on first use).
pub fn metrics_handle() -> PrometheusHandle {
    static HANDLE: OnceLock<PrometheusHandle> = OnceLock::new();
    HANDLE
        .get_or_init(|| {
            let builder = PrometheusBuilder::new()
                .set_buckets_for_metric(Matcher::Suffix("_seconds".into()), BUCKETS)
                .unwrap_or_else(|_| PrometheusBuilder::new());
            let recorder = builder.build_recorder();
            let handle = recorder.handle();
            // another recorder may be installed already (tests); then this handle just stays empty
            let _ = metrics::set_global_recorder(recorder);
            // either way a global recorder is in place from now on: handles made from it stay
            // valid, so [`RouteMetrics`] may keep them
            RECORDER_SET.store(true, Ordering::Release);
            handle
        })
        .clone()
}

/// Set once the process-wide recorder is installed (metric handles made before it would be
/// no-ops, so none are kept before).
static RECORDER_SET: AtomicBool = AtomicBool::new(false);

/// The handles of a counter `counter{<key_label>, <code_label>}` and a histogram
/// `histogram{<key_label>}` (e.g. `http_requests_total{route, status}` and
/// `http_request_duration_seconds{route}`), made once per key and code and kept. Building a metric key per
/// request allocates its label strings and hashes them into the registry; a kept handle is
/// one atomic add (the same series, the same values).
pub struct RouteMetrics {
    counter: &'static str,
    key_label: &'static str,
    code_label: &'static str,
    histogram: &'static str,
    routes: LazyLock<RwLock<HashMap<String, RouteEntry, RouteKeyHasher>>>,
}

/// FNV-1a for the keys of [`RouteMetrics`]: they are the server's own route templates, gRPC
/// paths and op names (a few dozen short strings, never a client's text), so SipHash's
/// flooding resistance buys nothing, and it cost more than the rest of the lookup.
#[derive(Clone, Copy, Default)]
struct RouteKeyHasher;

impl std::hash::BuildHasher for RouteKeyHasher {
    type Hasher = Fnv1a;
    fn build_hasher(&self) -> Fnv1a {
        Fnv1a(0xcbf2_9ce4_8422_2325)
    }
}

/// The 64-bit FNV-1a state.
struct Fnv1a(u64);

impl std::hash::Hasher for Fnv1a {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn finish(&self) -> u64 {
        self.0
    }
}

struct RouteEntry {
    duration: Histogram,
    by_code: Vec<(String, Counter)>,
}

impl RouteMetrics {
    /// A set for the counter `counter{key_label, code_label}` and the histogram
    /// `histogram{key_label}`.
    pub const fn new(
        counter: &'static str,
        key_label: &'static str,
        code_label: &'static str,
        histogram: &'static str,
    ) -> Self {
        RouteMetrics {
            counter,
            key_label,
            code_label,
            histogram,
            routes: LazyLock::new(|| RwLock::new(HashMap::with_hasher(RouteKeyHasher))),
        }
    }

    fn make_counter(&self, route: &str, code: &str) -> Counter {
        metrics::counter!(self.counter, self.key_label => route.to_string(), self.code_label => code.to_string())
    }

    fn make_histogram(&self, route: &str) -> Histogram {
        metrics::histogram!(self.histogram, self.key_label => route.to_string())
    }

    /// Counts one request of key `route` (route, method, op) that ended with `code`, and
    /// its duration in `seconds`.
    pub fn record(&self, route: &str, code: &str, seconds: f64) {
        if !RECORDER_SET.load(Ordering::Acquire) {
            self.make_counter(route, code).increment(1);
            self.make_histogram(route).record(seconds);
            return;
        }
        {
            let routes = self.routes.read().unwrap_or_else(|p| p.into_inner());
            if let Some(e) = routes.get(route)
                && let Some((_, c)) = e.by_code.iter().find(|(k, _)| k == code)
            {
                c.increment(1);
                e.duration.record(seconds);
                return;
            }
        }
        let mut routes = self.routes.write().unwrap_or_else(|p| p.into_inner());
        let e = routes
            .entry(route.to_string())
            .or_insert_with(|| RouteEntry {
                duration: self.make_histogram(route),
                by_code: Vec::new(),
            });
        let counter = match e.by_code.iter().find(|(k, _)| k == code) {
            Some((_, c)) => c.clone(),
            None => {
                let c = self.make_counter(route, code);
                e.by_code.push((code.to_string(), c.clone()));
                c
            }
        };
        counter.increment(1);
        e.duration.record(seconds);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::hash::{BuildHasher, Hasher};

    /// The published FNV-1a 64-bit test vectors.
    #[test]
    fn route_key_hasher_is_fnv1a() {
        let hash = |s: &[u8]| {
            let mut h = RouteKeyHasher.build_hasher();
            h.write(s);
            h.finish()
        };
        assert_eq!(hash(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(hash(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(hash(b"foobar"), 0x8594_4171_f739_67e8);
    }
}
