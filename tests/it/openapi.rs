//! The committed `openapi.json` equals the document generated from the types
//! (`UPDATE_OPENAPI=1 cargo test openapi` rewrites it).

#[test]
fn committed_openapi_matches_the_types() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/openapi.json");
    let generated = pulso::http::openapi::document_json() + "\n";
    if std::env::var_os("UPDATE_OPENAPI").is_some() {
        std::fs::write(path, &generated).unwrap();
    }
    let committed = std::fs::read_to_string(path).unwrap_or_default();
    assert!(
        committed == generated,
        "openapi.json is out of date with the types; run UPDATE_OPENAPI=1 cargo test openapi and commit it"
    );
}
