#!/usr/bin/env python3
"""Client half of scripts/container-smoke.sh: talks to a pulso container over its
published loopback ports.

    container_probe.py doors  --http URL --grpc HOST:PORT --cases FILE
        POST /v1/c2d (checked against a fixture's expected answer), the same request as
        pulso.v1.AnalysisService/C2d over gRPC (checked equal to HTTP field by field), and
        the gRPC health service (SERVING).
    container_probe.py submit --http URL --cases FILE --state FILE
        POST /v1/jobs with a few c2d items (and one invalid one), waits for the job to end,
        reads its results and saves {id, total, results} to FILE.
    container_probe.py results --http URL --state FILE
        GET /v1/jobs/{id} and /v1/jobs/{id}/results from a (new) container and checks the
        job and its results are the ones saved.

Needs grpcio and grpcio-tools (the stubs are generated from proto/ at run time, as in
scripts/grpc_crosscheck.py, whose helpers it reuses). Exit 0 on success, 1 on failure.
"""

import argparse
import json
import os
import sys
import tempfile
import time
import urllib.error
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import grpc_crosscheck as cc  # noqa: E402


def fail(msg):
    print(f"FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def http(method, url, body=None, timeout=10):
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, method=method, headers={
        "Content-Type": "application/json", "Accept": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=timeout) as r:
            return r.status, json.loads(r.read() or b"null")
    except urllib.error.HTTPError as e:
        raw = e.read()
        try:
            return e.code, json.loads(raw)
        except ValueError:
            return e.code, raw.decode("utf-8", "replace")


def c2d_cases(path):
    return [c for c in cc.load_cases(path) if c.get("op") == "c2d" and "expect" in c
            and isinstance(c["expect"], dict) and "system" in c["expect"]]


def close(a, b, rel, abs_):
    """a and b (numbers or nested lists) within abs_ + rel * |b|."""
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(close(x, y, rel, abs_) for x, y in zip(a, b))
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return abs(a - b) <= abs_ + rel * abs(b)
    return a == b


def doors(args):
    cases = c2d_cases(args.cases)
    if not cases:
        fail(f"no c2d case with an expected system in {args.cases}")
    case = cases[0]
    req, want = case["request"], case["expect"]["system"]
    tol = case.get("tol", {})
    rel, abs_ = float(tol.get("rel", 1e-9)), float(tol.get("abs", 0.0))

    status, got = http("POST", args.http + "/v1/c2d", req)
    if status != 200 or not isinstance(got, dict):
        fail(f"HTTP POST /v1/c2d: {status} {str(got)[:300]}")
    for k, v in want.items():
        if not close(got["system"].get(k), v, rel, abs_):
            fail(f"HTTP c2d {case['id']}: system.{k} = {got['system'].get(k)!r}, expected {v!r}")
    print(f"HTTP  POST /v1/c2d ({case['id']}): 200, num={got['system']['num']} "
          f"den={got['system']['den']} (matches the fixture within rel {rel:g})")

    with tempfile.TemporaryDirectory(prefix="pulso-probe-") as tmp:
        cc.generate_stubs(tmp)
        door = cc.GrpcDoor(args.grpc, 10.0)
        door.wait_ready()
        kind, answer = door.call("c2d", req)
        if kind != "ok":
            fail(f"gRPC C2d: {answer}")
        diffs = []
        cc.compare(answer, got, "", 1e-12, diffs)
        if diffs:
            fail("gRPC C2d differs from HTTP:\n  " + "\n  ".join(diffs[:10]))
        print(f"gRPC  pulso.v1.AnalysisService/C2d ({case['id']}): OK, equal to HTTP "
              f"(num={answer['system']['num']})")
        health = door.health("")
        if health != "SERVING":
            fail(f"gRPC health: {health}")
        print(f"gRPC  grpc.health.v1.Health/Check: {health}")


def submit(args):
    cases = c2d_cases(args.cases)[:5]
    items = [{"id": c["id"], "op": "c2d", "params": c["request"]} for c in cases]
    items.append({"id": "invalid-ts", "op": "c2d",
                  "params": {"system": {"num": [1.0], "den": [1.0, 1.0]}, "ts": -1.0}})
    status, job = http("POST", args.http + "/v1/jobs", {"requests": items})
    if status != 202 or not isinstance(job, dict) or "id" not in job:
        fail(f"POST /v1/jobs: {status} {str(job)[:300]}")
    job_id = job["id"]
    print(f"HTTP  POST /v1/jobs: 202, id {job_id}, {len(items)} items")
    deadline = time.monotonic() + args.timeout
    while True:
        status, view = http("GET", f"{args.http}/v1/jobs/{job_id}")
        if status != 200:
            fail(f"GET /v1/jobs/{job_id}: {status} {str(view)[:300]}")
        if view.get("status") in ("succeeded", "failed", "cancelled"):
            break
        if time.monotonic() > deadline:
            fail(f"job {job_id} still {view.get('status')} after {args.timeout} s")
        time.sleep(0.1)
    if view["status"] != "succeeded":
        fail(f"job {job_id} ended {view['status']}: {view}")
    status, page = http("GET", f"{args.http}/v1/jobs/{job_id}/results")
    if status != 200:
        fail(f"GET /v1/jobs/{job_id}/results: {status} {str(page)[:300]}")
    results = page["results"]
    if len(results) != len(items) or page.get("next_offset") is not None:
        fail(f"{len(results)} results (next_offset {page.get('next_offset')}) for {len(items)} items")
    oks = [r["ok"] for r in results]
    if oks != [True] * (len(items) - 1) + [False]:
        fail(f"unexpected ok flags {oks}")
    with open(args.state, "w") as f:
        json.dump({"id": job_id, "total": len(items), "results": results}, f)
    print(f"HTTP  GET /v1/jobs/{job_id}/results: {len(results)} results "
          f"({sum(oks)} ok, {len(oks) - sum(oks)} error: {results[-1]['error']['code']})")


def results(args):
    with open(args.state) as f:
        saved = json.load(f)
    job_id = saved["id"]
    status, view = http("GET", f"{args.http}/v1/jobs/{job_id}")
    if status != 200 or view.get("status") != "succeeded":
        fail(f"GET /v1/jobs/{job_id} after the restart: {status} {str(view)[:300]}")
    status, page = http("GET", f"{args.http}/v1/jobs/{job_id}/results")
    if status != 200:
        fail(f"GET /v1/jobs/{job_id}/results after the restart: {status} {str(page)[:300]}")
    if page["results"] != saved["results"]:
        fail(f"job {job_id}: the results read after the restart differ from those before")
    print(f"HTTP  GET /v1/jobs/{job_id}/results after the restart: status {view['status']}, "
          f"{len(page['results'])} results, identical to those read before")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("doors")
    d.add_argument("--http", required=True)
    d.add_argument("--grpc", required=True)
    d.add_argument("--cases", required=True)
    s = sub.add_parser("submit")
    s.add_argument("--http", required=True)
    s.add_argument("--cases", required=True)
    s.add_argument("--state", required=True)
    s.add_argument("--timeout", type=float, default=30.0)
    r = sub.add_parser("results")
    r.add_argument("--http", required=True)
    r.add_argument("--state", required=True)
    args = ap.parse_args()
    args.http = args.http.rstrip("/")
    {"doors": doors, "submit": submit, "results": results}[args.cmd](args)


if __name__ == "__main__":
    main()
