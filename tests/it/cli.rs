//! `pulso batch` on real files and pipes: bad lines become error lines, never a crash.

use std::io::Write;
use std::process::{Command, Stdio};

use serde_json::Value;

fn batch(input: &str) -> (std::process::ExitStatus, Vec<Value>) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_pulso"))
        .arg("batch")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let lines = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    (out.status, lines)
}

#[test]
fn a_bad_line_yields_an_error_line_and_the_rest_runs() {
    let input = concat!(
        r#"{"id": "ok1", "op": "c2d", "params": {"system": {"num": [3], "den": [1, 2, 0]}, "ts": 1, "method": "zoh"}}"#,
        "\n",
        "this is not json\n",
        "\n",
        r#"{"id": "bad", "op": "c2d", "params": {"system": {"num": [1], "den": [0]}, "ts": 1}}"#,
        "\n",
        r#"{"id": "ok2", "op": "analyze", "params": {"system": {"expr": "6/((s+1)*(s+4))"}}}"#,
        "\n"
    );
    let (status, lines) = batch(input);
    assert!(status.success());
    assert_eq!(lines.len(), 4);
    assert_eq!(lines[0]["id"], "ok1");
    assert_eq!(lines[0]["ok"], true);
    // zoh 3/(s(s+2)), T = 1: 0.75 (1.135335 z + 0.593994) / ((z-1)(z-0.135335))
    let num = lines[0]["result"]["system"]["num"].as_array().unwrap();
    assert!((num[0].as_f64().unwrap() - 0.75 * 1.135335283236613).abs() < 1e-12);
    assert_eq!(lines[1]["ok"], false);
    assert_eq!(lines[1]["id"], Value::Null);
    assert_eq!(lines[1]["error"]["field"], Value::Null);
    // the unreadable line names its input line (the 2nd)
    assert_eq!(lines[1]["error"]["line"], 2);
    assert!(
        lines[1]["error"]["message"]
            .as_str()
            .unwrap()
            .starts_with("line 2: the line is not valid JSON"),
        "{}",
        lines[1]
    );
    // a result with an id has no line member
    assert!(lines[2]["error"].get("line").is_none(), "{}", lines[2]);
    assert_eq!(lines[2]["id"], "bad");
    assert_eq!(lines[2]["error"]["field"], "/params/system/den");
    assert_eq!(lines[3]["result"]["dc_gain"], 1.5);
}

#[test]
fn unreadable_input_file_is_a_nonzero_exit() {
    let st = Command::new(env!("CARGO_BIN_EXE_pulso"))
        .args(["batch", "--input", "/nonexistent/in.ndjson"])
        .stderr(Stdio::null())
        .status()
        .unwrap();
    assert!(!st.success());
}

/// Kills the child process when dropped (also when an assertion fails).
struct KillOnDrop(std::process::Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn server_logs_written_to_a_file_carry_no_colour_codes() {
    use std::time::{Duration, Instant};
    let free_port = || {
        std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port()
    };
    let (http, grpc) = (free_port(), free_port());
    let dir = std::env::temp_dir().join(format!("pulso-log-colour-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log_path = dir.join("server.log");
    let log = std::fs::File::create(&log_path).unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_pulso"))
        .args([
            "serve",
            "--http-addr",
            &format!("127.0.0.1:{http}"),
            "--grpc-addr",
            &format!("127.0.0.1:{grpc}"),
        ])
        .env("PULSO_JOB_STORE", "memory")
        .env("RUST_LOG", "info")
        .env_remove("PULSO_LOG_FORMAT")
        .stdout(Stdio::null())
        .stderr(log)
        .spawn()
        .unwrap();
    let _server = KillOnDrop(child);
    let t = Instant::now();
    let text = loop {
        let text = std::fs::read_to_string(&log_path).unwrap_or_default();
        if text.contains("pulso is serving") {
            break text;
        }
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "the server did not log its start: {text:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    drop(_server);
    std::fs::remove_dir_all(&dir).ok();
    // stderr is a file, not a terminal: no ESC byte anywhere, and the fields are written
    // plainly (with colour on, the key, the `=` and the value are separated by codes)
    assert!(
        !text.contains('\u{1b}'),
        "colour codes in a log file: {text:?}"
    );
    assert!(
        text.contains(&format!("http_addr=127.0.0.1:{http}")),
        "the start line names its address plainly: {text:?}"
    );
}
