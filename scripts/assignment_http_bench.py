#!/usr/bin/env python3
"""Times a class through POST /v1/assignments/grade of a running pulso: once answered at
once (200) and once as a job (Prefer: respond-async -> 202, poll GET /v1/jobs/{id}, then
every result as NDJSON), and checks both give every student full marks and the same
results. Used by scripts/assignment-bench.sh.

  assignment_http_bench.py --base-url http://127.0.0.1:PORT --assignment a.toml --subs DIR
"""
import argparse
import glob
import json
import sys
import time
import tomllib
import urllib.request


def post(url, body, headers):
    req = urllib.request.Request(url, data=body, method="POST",
                                 headers={"Content-Type": "application/json", **headers})
    with urllib.request.urlopen(req, timeout=300) as r:
        return r.status, r.read()


def get(url, accept="application/json"):
    req = urllib.request.Request(url, headers={"Accept": accept})
    with urllib.request.urlopen(req, timeout=300) as r:
        return r.read()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--base-url", required=True)
    ap.add_argument("--assignment", required=True)
    ap.add_argument("--subs", required=True)
    ap.add_argument("--full", type=float, required=True, help="the full score")
    args = ap.parse_args()
    with open(args.assignment, "rb") as f:
        assignment = tomllib.load(f)
    subs = []
    for p in sorted(glob.glob(f"{args.subs}/*.json")):
        with open(p) as f:
            subs.append(json.load(f))
    body = json.dumps({"assignment": assignment, "submissions": subs}).encode()
    url = f"{args.base_url}/v1/assignments/grade"

    t0 = time.perf_counter()
    status, out = post(url, body, {})
    t_sync = time.perf_counter() - t0
    if status != 200:
        sys.exit(f"at once: HTTP {status}")
    at_once = json.loads(out)["results"]

    t0 = time.perf_counter()
    status, out = post(url, body, {"Prefer": "respond-async"})
    if status != 202:
        sys.exit(f"as a job: HTTP {status}")
    job = json.loads(out)["job"]
    t_accepted = time.perf_counter() - t0
    for _ in range(6000):
        view = json.loads(get(f"{args.base_url}/v1/jobs/{job['id']}"))
        if view["status"] in ("succeeded", "failed", "cancelled"):
            break
        time.sleep(0.01)
    if view["status"] != "succeeded":
        sys.exit(f"the job ended {view['status']}")
    lines = get(f"{args.base_url}/v1/jobs/{job['id']}/results", "application/x-ndjson")
    t_job = time.perf_counter() - t0
    results = [json.loads(line) for line in lines.splitlines() if line.strip()]

    bad = [r["student"] for r in at_once if r["score"] != args.full]
    if bad or len(at_once) != len(subs):
        sys.exit(f"at once: {len(at_once)} results, not full marks: {bad[:5]}")
    if [r["result"] for r in results] != at_once:
        sys.exit("the job's results differ from the synchronous answer")
    print(f"HTTP, {len(subs)} students: at once {t_sync:.2f} s (200); as a job {t_job:.2f} s "
          f"end to end (202 after {t_accepted:.2f} s, then polled, results as NDJSON, "
          f"{len(lines) / 1e6:.1f} MB); the same {len(results)} results")


if __name__ == "__main__":
    main()
