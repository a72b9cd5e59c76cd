#!/usr/bin/env python3
"""The jobs benchmark: one 10 000-item mixed workload (c2d, feedback, margins, step with
1 000 points) end to end -- submit to last result read -- as an async job, and the same
items through the synchronous batch (POST /v1/batch) and the offline CLI (pulso batch).

Usage: jobs.py --base-url URL --label NAME [--bin target/release/pulso] [--sync] [--cli]
Prints one JSON object per measurement (label, items, seconds, items_per_s; the results
stream's bytes and MB/s, read again once the job is done; the job / sync batch ratio)."""
import argparse, json, os, subprocess, sys, tempfile, time, urllib.request

def items(n):
    out = []
    for i in range(n):
        k = 1.0 + (i % 97) / 10.0
        kind = i % 4
        if kind == 0:
            op, params = "c2d", {"system": {"num": [k], "den": [1, 3, 2 + k]}, "ts": 0.1, "method": ["zoh", "foh", "tustin", "matched"][i % 4 // 1 % 4]}
        elif kind == 1:
            op, params = "feedback", {"plant": {"num": [k], "den": [1, 2, 1, 0]}, "controller": {"num": [2, 1], "den": [1, 5]}}
        elif kind == 2:
            op, params = "margins", {"system": {"num": [k * 10], "den": [1, 6, 11, 6], "delay": 0.05}}
        else:
            op, params = "step", {"system": {"num": [k], "den": [1, 0.8, k]}, "n_points": 1000}
        out.append({"id": i, "op": op, "params": params})
    return out

def http(method, url, body=None, headers=None, timeout=600):
    req = urllib.request.Request(url, data=body, method=method, headers=headers or {})
    with urllib.request.urlopen(req, timeout=timeout) as r:
        return r.status, r.read()

def read_stream(url):
    """GET an NDJSON results stream, read in 1 MiB chunks: (lines, bytes)."""
    req = urllib.request.Request(url, headers={"accept": "application/x-ndjson"})
    n = size = 0
    with urllib.request.urlopen(req, timeout=600) as r:
        while True:
            chunk = r.read(1 << 20)
            if not chunk:
                break
            n += chunk.count(b"\n")
            size += len(chunk)
    return n, size

def run_job(base, its):
    """Submit, follow the results stream to its end (it ends after the last result); then
    read the finished job's whole stream again, timed alone: (seconds end to end, result
    bytes, seconds of the second read)."""
    body = json.dumps({"requests": its}).encode()
    t0 = time.perf_counter()
    _, raw = http("POST", f"{base}/v1/jobs", body, {"content-type": "application/json"})
    job = json.loads(raw)
    url = f"{base}/v1/jobs/{job['id']}/results"
    n, size = read_stream(url)
    dt = time.perf_counter() - t0
    assert n == len(its), (n, len(its))
    t1 = time.perf_counter()
    n2, size2 = read_stream(url)
    dt2 = time.perf_counter() - t1
    assert (n2, size2) == (n, size), (n2, size2, n, size)
    return dt, size, dt2

def run_sync(base, its):
    body = json.dumps({"requests": its}).encode()
    t0 = time.perf_counter()
    _, raw = http("POST", f"{base}/v1/batch", body, {"content-type": "application/json"})
    dt = time.perf_counter() - t0
    assert len(json.loads(raw)["results"]) == len(its)
    return dt

def run_cli(binary, its):
    with tempfile.NamedTemporaryFile("w", suffix=".jsonl", delete=False) as f:
        for it in its:
            f.write(json.dumps(it) + "\n")
        path = f.name
    try:
        t0 = time.perf_counter()
        out = subprocess.run([binary, "batch", "--input", path], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, check=True).stdout
        dt = time.perf_counter() - t0
    finally:
        os.unlink(path)
    assert out.count(b"\n") == len(its)
    return dt

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--base-url")
    ap.add_argument("--label", default="job")
    ap.add_argument("--bin")
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--sync", action="store_true")
    ap.add_argument("--cli", action="store_true")
    a = ap.parse_args()
    its = items(a.n)
    def emit(label, dt):
        print(json.dumps({"label": label, "items": a.n, "seconds": round(dt, 3), "items_per_s": round(a.n / dt)}), flush=True)
    if a.base_url:
        run_sync(a.base_url, its[:200])  # warm up
        dt, size, dt_read = run_job(a.base_url, its)
        emit(a.label, dt)
        print(json.dumps({"label": f"{a.label}: results stream of the finished job", "bytes": size,
                          "seconds": round(dt_read, 3), "mb_per_s": round(size / dt_read / 1e6, 1),
                          "target_mb_per_s": 200}), flush=True)
        if a.sync:
            ds = run_sync(a.base_url, its)
            emit("sync batch (POST /v1/batch)", ds)
            print(json.dumps({"label": f"{a.label} / sync batch", "ratio": round(dt / ds, 2),
                              "target": 1.5}), flush=True)
    if a.cli:
        emit("CLI (pulso batch)", run_cli(a.bin, its))

if __name__ == "__main__":
    main()
