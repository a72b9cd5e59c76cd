//! The playground at `GET /`: a static page (HTML, CSS, JS embedded in the binary, no CDN,
//! no build step) that calls only the public API (`/v1/c2d`, `/v1/step`, `/v1/margins`,
//! `/v1/steady_state`, `/v1/analyze`, `/v1/plot/...`) from the browser. Query parameters
//! fill the form and run it (`/?expr=5*exp(-1.3*s)/(s%2B3)^2&ts=1&method=pulse&run=1`, and
//! for the response of G(z): `input=sine&amp=2&param=0.5&phase=30&ic=1,0.5`);
//! `only=step|response|bode|nyquist|pzmap` shows one plot alone (for screenshots).

use axum::extract::Path;
use axum::http::{HeaderName, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};

use super::problem::ProblemResponse;
use crate::error::{ApiError, ErrorKind};

/// The page.
pub const INDEX_HTML: &str = include_str!("playground/index.html");
/// Its script.
pub const PLAYGROUND_JS: &str = include_str!("playground/playground.js");
/// Its style sheet.
pub const PLAYGROUND_CSS: &str = include_str!("playground/playground.css");

/// The files under `/static/`: name, media type, contents.
pub const STATIC_FILES: [(&str, &str, &str); 2] = [
    (
        "playground.js",
        "text/javascript; charset=utf-8",
        PLAYGROUND_JS,
    ),
    ("playground.css", "text/css; charset=utf-8", PLAYGROUND_CSS),
];

/// The page's content security policy: its own files and the API, nothing else.
pub const CSP: &str = "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; connect-src 'self'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'";

fn asset(media_type: &'static str, body: &'static str) -> Response {
    let mut r = (StatusCode::OK, body).into_response();
    let h = r.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static(media_type));
    // embedded in the binary: the same for one build; revalidate cheaply
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    h.insert(
        HeaderName::from_static("x-content-type-options"),
        HeaderValue::from_static("nosniff"),
    );
    r
}

/// `GET /`.
pub async fn index() -> Response {
    let mut r = asset("text/html; charset=utf-8", INDEX_HTML);
    r.headers_mut().insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(CSP),
    );
    r
}

/// `GET /static/{file}`.
pub async fn static_file(Path(file): Path<String>) -> Result<Response, ProblemResponse> {
    STATIC_FILES
        .iter()
        .find(|(name, _, _)| *name == file)
        .map(|(_, mt, body)| asset(mt, body))
        .ok_or_else(|| {
            ProblemResponse(ApiError::new(
                ErrorKind::NotFound,
                format!(
                    "no static file '{file}'; the playground's files are {}",
                    STATIC_FILES.map(|f| f.0).join(", ")
                ),
            ))
        })
}
