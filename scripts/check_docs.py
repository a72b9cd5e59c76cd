#!/usr/bin/env python3
"""Runs the command blocks of README.md and docs/*.md that are marked runnable, against a
release server of its own on loopback, and fails when one of them exits non-zero.

    scripts/check_docs.py --bin target/release/pulso [--python VENV/bin/python] [--list]

A block is runnable when the line before its opening fence is one of

    <!-- runnable -->          a ```sh block; every curl in it must get a 2xx answer
    <!-- runnable: error -->   a ```sh block whose curl shows an error answer on purpose
    <!-- runnable: grpc -->    a ```sh or ```python block that needs grpcio and
                               grpcio-tools: run with --python, else reported as skipped
    <!-- runnable: output -->  a ```sh block (2xx answers, as `runnable`) whose standard
                               output is shown in the fence that follows it (after blank
                               lines only): the shown output is checked against the real one
    <!-- runnable: error-output -->   the same for a block showing an error on purpose

How a shown output is compared with the real one: both are read as one JSON value (or, when
the text is not one value, as one JSON value per non-empty line); objects must have the
same members, except that an object with the member `"...": "..."` shows only some of
them (each shown member must be there); arrays must have the same length; numbers agree to
a relative 1e-12 (absolute 1e-300), so the last digit may differ between machines but no
figure may be stale; strings, booleans and nulls are equal. An output that is not JSON is
compared as text (trailing spaces ignored). On a mismatch the real output is printed, to be
pasted into the document.

(the marker and the fence may be indented, as inside a list item). Every block runs in its
own process, with `set -euo pipefail` for shell blocks, in one scratch directory shared by
all blocks in file order (so a file made by one block is there for the next), which links
the repository's scripts/, proto/, examples/ and tests/ so that commands written for the
repository root work. `pulso` on the PATH is the binary under test, `python` the --python
interpreter; PYTHONPATH is the scratch directory's gen/python (where the README generates
the gRPC stubs). The documented addresses localhost:8080 / 127.0.0.1:8080 and :50051 are
rewritten to the server's free loopback ports. The server runs with the in-memory job
store; it is started and stopped (SIGTERM, then wait) by its PID.

Prints one line per block and ends with `check_docs: N passed, M failed, K skipped`; the
exit status is 0 only when no block failed and at least one ran.
"""

import argparse
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MARKER = re.compile(r"^(\s*)<!--\s*runnable(?::\s*([a-z-]+))?\s*-->\s*$")
FENCE = re.compile(r"^(\s*)```(\w*)\s*$")
KINDS = {None, "error", "grpc", "output", "error-output"}
NUM_REL = 1e-12
NUM_ABS = 1e-300
BLOCK_TIMEOUT_S = 180


def blocks_of(path):
    """The runnable blocks of one Markdown file: (line of the fence, language, kind, text)."""
    lines = open(path, encoding="utf-8").read().split("\n")
    found = []
    i = 0
    while i < len(lines):
        m = MARKER.match(lines[i])
        if not m:
            i += 1
            continue
        kind = m.group(2)
        f = FENCE.match(lines[i + 1]) if i + 1 < len(lines) else None
        if kind not in KINDS or not f or f.group(2) not in ("sh", "bash", "python"):
            raise SystemExit(f"{path}:{i + 1}: a runnable marker must be followed by a ```sh "
                             f"or ```python fence, kind one of runnable, runnable: error, "
                             f"runnable: grpc")
        indent = f.group(1)
        body = []
        j = i + 2
        while j < len(lines) and lines[j].strip() != "```":
            line = lines[j]
            body.append(line[len(indent):] if line.startswith(indent) else line.lstrip())
            j += 1
        if j == len(lines):
            raise SystemExit(f"{path}:{i + 2}: the block is not closed")
        shown = None
        if kind in ("output", "error-output"):
            k = j + 1
            while k < len(lines) and not lines[k].strip():
                k += 1
            g = FENCE.match(lines[k]) if k < len(lines) else None
            if not g:
                raise SystemExit(f"{path}:{j + 2}: a `runnable: {kind}` block must be followed "
                                 f"by the fence that shows its output")
            shown_lines = []
            k += 1
            while k < len(lines) and lines[k].strip() != "```":
                shown_lines.append(lines[k])
                k += 1
            if k == len(lines):
                raise SystemExit(f"{path}:{j + 2}: the output block is not closed")
            shown = "\n".join(shown_lines) + "\n"
            j = k
        found.append((i + 2, f.group(2), kind, "\n".join(body) + "\n", shown))
        i = j + 1
    return found


def json_values(text):
    """The text as one JSON value, else one value per non-empty line, else None."""
    try:
        return [json.loads(text)]
    except ValueError:
        pass
    try:
        return [json.loads(l) for l in text.split("\n") if l.strip()]
    except ValueError:
        return None


def same_value(shown, real, where="", notes=None):
    """Whether a shown JSON value agrees with the real one (the rules in the docstring);
    the first disagreement's JSON pointer and values are appended to `notes`."""
    def fail(msg):
        if notes is not None and not notes:
            notes.append(f"{where or '/'}: {msg}")
        return False
    if isinstance(shown, bool) or isinstance(real, bool) or shown is None or real is None:
        if type(shown) is type(real) and shown == real:
            return True
        return fail(f"shown {json.dumps(shown)}, real {json.dumps(real)}")
    if isinstance(shown, (int, float)) and isinstance(real, (int, float)):
        ok = abs(shown - real) <= max(NUM_REL * max(abs(shown), abs(real)), NUM_ABS)
        return ok or fail(f"shown {shown!r}, real {real!r}")
    if isinstance(shown, dict) and isinstance(real, dict):
        partial = shown.get("...") == "..."
        keys = [k for k in shown if not (partial and k == "...")]
        missing = [k for k in keys if k not in real]
        if missing:
            return fail(f"shown member(s) {missing} not in the real output")
        extra = [] if partial else [k for k in real if k not in shown]
        if extra:
            return fail(f"real member(s) {extra} not shown (add them, or \"...\": \"...\")")
        return all(same_value(shown[k], real[k], f"{where}/{k}", notes) for k in keys)
    if isinstance(shown, list) and isinstance(real, list):
        if len(shown) != len(real):
            return fail(f"shown {len(shown)} elements, real {len(real)}")
        return all(same_value(a, b, f"{where}/{i}", notes)
                   for i, (a, b) in enumerate(zip(shown, real)))
    if isinstance(shown, str) and isinstance(real, str):
        return shown == real or fail(f"shown {json.dumps(shown)}, real {json.dumps(real)}")
    return fail(f"shown {json.dumps(shown)}, real {json.dumps(real)} (another type)")


def output_mismatch(shown, real):
    """None when the shown output agrees with the real one, else what differs."""
    a, b = json_values(shown), json_values(real)
    if a is None or b is None:
        strip = lambda t: [l.rstrip() for l in t.strip("\n").split("\n")]
        return None if strip(shown) == strip(real) else "the text differs"
    if len(a) != len(b):
        return f"shown {len(a)} JSON values, real {len(b)}"
    notes = []
    for i, (x, y) in enumerate(zip(a, b)):
        if not same_value(x, y, "" if len(a) == 1 else f"(line {i + 1})", notes):
            return notes[0] if notes else "differs"
    return None


def doc_files():
    docs = os.path.join(REPO, "docs")
    return [os.path.join(REPO, "README.md")] + sorted(
        os.path.join(docs, f) for f in os.listdir(docs) if f.endswith(".md"))


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_healthy(binary, http_port, server, timeout_s=30.0):
    url = f"http://127.0.0.1:{http_port}/healthz"
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if server.poll() is not None:
            raise SystemExit(f"the server exited with {server.returncode} before it was healthy")
        ok = subprocess.run([binary, "healthcheck", "--url", url],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode == 0
        if ok:
            return
        time.sleep(0.1)
    raise SystemExit(f"the server did not answer {url} within {timeout_s} s")


def rewrite_addresses(text, http_port, grpc_port):
    text = re.sub(r"\b(localhost|127\.0\.0\.1):8080\b", f"127.0.0.1:{http_port}", text)
    return re.sub(r"\b(localhost|127\.0\.0\.1):50051\b", f"127.0.0.1:{grpc_port}", text)


def python_has_grpc(python):
    if not python:
        return False
    r = subprocess.run([python, "-c", "import grpc, grpc_tools, google.protobuf"],
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return r.returncode == 0


SH_PRELUDE = """set -euo pipefail
curl() { command curl --fail-with-body "$@"; }   # a 4xx/5xx answer fails the block
"""
SH_PRELUDE_ERROR = """set -euo pipefail
"""


def run_block(lang, kind, text, work, env, python):
    if lang == "python":
        cmd = [python, "-"]
        stdin = text
    else:
        cmd = ["bash", "-s"]
        erroring = kind in ("error", "error-output")
        stdin = (SH_PRELUDE_ERROR if erroring else SH_PRELUDE) + text
    try:
        r = subprocess.run(cmd, input=stdin, cwd=work, env=env, text=True,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           timeout=BLOCK_TIMEOUT_S)
        return r.returncode, r.stdout, r.stderr
    except subprocess.TimeoutExpired as e:
        return 124, e.stdout or "", f"timed out after {BLOCK_TIMEOUT_S} s"


def tail(s, n=15):
    lines = (s or "").rstrip("\n").split("\n")
    return "\n".join("    | " + l for l in lines[-n:]) if s and s.strip() else "    | (nothing)"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin", default=os.path.join(REPO, "target", "release", "pulso"),
                    help="the pulso binary (default target/release/pulso)")
    ap.add_argument("--python", default=None,
                    help="a Python with grpcio and grpcio-tools for the gRPC blocks")
    ap.add_argument("--list", action="store_true", help="list the runnable blocks and exit")
    ap.add_argument("--verbose", action="store_true", help="print every block's output")
    args = ap.parse_args()

    plan = [(os.path.relpath(f, REPO), b) for f in doc_files() for b in blocks_of(f)]
    if args.list:
        for f, (line, lang, kind, text, _) in plan:
            print(f"{f}:{line} {lang} {kind or 'runnable'}\n{tail(text, 100)}")
        return 0
    if not plan:
        print("check_docs: no runnable block found")
        return 1
    binary = os.path.abspath(args.bin)
    if not os.access(binary, os.X_OK):
        print(f"check_docs: {binary} is not an executable (build it: cargo build --release)")
        return 1
    python = os.path.abspath(args.python) if args.python else None
    grpc_ok = python_has_grpc(python)

    work = tempfile.mkdtemp(prefix="pulso-docs-")
    bindir = os.path.join(work, ".bin")
    os.mkdir(bindir)
    os.symlink(binary, os.path.join(bindir, "pulso"))
    if python:
        # a wrapper, not a symlink: a venv's interpreter finds its pyvenv.cfg only when it is
        # started by its own path
        shim = os.path.join(bindir, "python")
        with open(shim, "w") as sh:
            sh.write(f'#!/bin/sh\nexec "{python}" "$@"\n')
        os.chmod(shim, 0o755)
    for d in ("scripts", "proto", "examples", "tests"):
        os.symlink(os.path.join(REPO, d), os.path.join(work, d))
    http_port, grpc_port = free_port(), free_port()
    env = dict(os.environ)
    env.update({
        "PATH": bindir + os.pathsep + env.get("PATH", ""),
        "PYTHONPATH": os.path.join(work, "gen", "python"),
        "PULSO_JOB_STORE": "memory",
        "RUST_LOG": "warn",
    })
    server_env = dict(env)
    server_env["PULSO_DATA_DIR"] = os.path.join(work, ".data")
    log = open(os.path.join(work, ".server.log"), "w")
    server = subprocess.Popen(
        [binary, "serve", "--http-addr", f"127.0.0.1:{http_port}",
         "--grpc-addr", f"127.0.0.1:{grpc_port}"],
        env=server_env, stdout=log, stderr=subprocess.STDOUT)
    passed = failed = skipped = 0
    try:
        wait_healthy(binary, http_port, server)
        print(f"check_docs: server PID {server.pid} on 127.0.0.1:{http_port} (HTTP), "
              f":{grpc_port} (gRPC); scratch {work}")
        for f, (line, lang, kind, text, shown) in plan:
            where = f"{f}:{line} ({lang}{', ' + kind if kind else ''})"
            if kind == "grpc" and not grpc_ok:
                skipped += 1
                print(f"skip {where}: needs --python with grpcio and grpcio-tools")
                continue
            code, out, err = run_block(lang, kind, rewrite_addresses(text, http_port, grpc_port),
                                       work, env, python or sys.executable)
            differs = output_mismatch(shown, out) if code == 0 and shown is not None else None
            if differs:
                failed += 1
                print(f"FAIL {where}: the output shown after the block is not the real one: "
                      f"{differs}\n  real output:\n{tail(out, 200)}")
            elif code == 0:
                passed += 1
                print(f"ok   {where}")
                if args.verbose:
                    print(tail(out, 40))
            else:
                failed += 1
                print(f"FAIL {where}: exit {code}\n  stdout:\n{tail(out)}\n  stderr:\n{tail(err)}")
    finally:
        if server.poll() is None:
            os.kill(server.pid, signal.SIGTERM)
            try:
                server.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.kill(server.pid, signal.SIGKILL)
                server.wait()
        log.close()
        stopped = server.returncode
    print(f"check_docs: {passed} passed, {failed} failed, {skipped} skipped")
    if stopped != 0:
        print(f"check_docs: the server exited with {stopped} on SIGTERM (log: {work}/.server.log)")
        return 1
    if failed == 0:
        shutil.rmtree(work, ignore_errors=True)
    else:
        print(f"check_docs: scratch directory kept for inspection: {work}")
    return 0 if failed == 0 and passed > 0 else 1


if __name__ == "__main__":
    sys.exit(main())
