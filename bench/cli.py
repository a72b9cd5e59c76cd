#!/usr/bin/env python3
"""The offline CLI benchmark (issue 17): `pulso batch` with one compute thread
(RAYON_NUM_THREADS=1), end to end through pipes (`cat FILE | pulso batch | cat >/dev/null`),
20 000 items of one kind at a time, in microseconds per item; beside it python-control doing
the same work in-process (no JSON, no process start), and the ratio.

Usage: cli.py [--bin target/release/pulso] [--items 20000] [--python-items 2000]
              [--baseline-bin OTHER_PULSO] [--runs 3]
Run under the python that has `control` (bench/cli.sh makes a venv). Each figure is the best
of --runs; a --baseline-bin is measured interleaved with --bin, in the same run.
Prints a Markdown table and one JSON line per measurement."""
import argparse, json, os, subprocess, sys, tempfile, time

# one BLAS thread, as pulso has one compute thread (and threads spinning on a shared
# machine make python-control look far slower than it is)
for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

WORK = {
    "c2d": ("c2d 2nd order, zoh",
            {"system": {"num": [1, -2], "den": [1, 3, 20]}, "ts": 0.1, "method": "zoh"}),
    "step": ("step, 1 000 points, with info",
             {"system": {"num": [8, 18, 32], "den": [1, 6, 14, 24]}, "t_final": 8, "n_points": 1000}),
    "margins": ("margins, 3rd order",
                {"system": {"num": [25], "den": [1, 10, 10, 10]}}),
}
TARGET_US = {"c2d": 4.0, "step": 60.0}

def pulso_us(binary, path, n):
    env = dict(os.environ, RAYON_NUM_THREADS="1")
    t0 = time.perf_counter()
    subprocess.run(f"cat {path} | {binary} batch 2>/dev/null | cat > /dev/null",
                   shell=True, check=True, env=env)
    return (time.perf_counter() - t0) / n * 1e6

def python_control_us(op, n):
    try:
        import numpy as np
        import control
    except ImportError:
        return None
    if op == "c2d":
        g = control.tf([1, -2], [1, 3, 20])
        def work():
            d = control.sample_system(g, 0.1, method="zoh")
            d.poles(); d.zeros()
    elif op == "step":
        g = control.tf([8, 18, 32], [1, 6, 14, 24])
        t = np.linspace(0, 8, 1000)
        def work():
            r = control.step_response(g, T=t)
            control.step_info(r.outputs, T=r.time)
    else:
        g = control.tf([25], [1, 10, 10, 10])
        def work():
            control.stability_margins(g)
    work()
    t0 = time.perf_counter()
    for _ in range(n):
        work()
    return (time.perf_counter() - t0) / n * 1e6

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default="target/release/pulso")
    ap.add_argument("--baseline-bin")
    ap.add_argument("--items", type=int, default=20000)
    ap.add_argument("--python-items", type=int, default=2000)
    ap.add_argument("--runs", type=int, default=3)
    a = ap.parse_args()
    bins = [("pulso", a.bin)] + ([("baseline", a.baseline_bin)] if a.baseline_bin else [])
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for op, (what, params) in WORK.items():
            path = os.path.join(d, f"{op}.jsonl")
            with open(path, "w") as f:
                for i in range(a.items):
                    f.write(json.dumps({"id": i, "op": op, "params": params}) + "\n")
            best = {name: float("inf") for name, _ in bins}
            for _ in range(a.runs):
                for name, b in bins:
                    best[name] = min(best[name], pulso_us(b, path, a.items))
            py = python_control_us(op, a.python_items)
            row = {"op": op, "what": what, "items": a.items, "pulso_us": round(best["pulso"], 2),
                   "python_control_us": None if py is None else round(py, 1),
                   "speedup": None if py is None else round(py / best["pulso"], 1),
                   "target_us": TARGET_US.get(op)}
            if a.baseline_bin:
                row["baseline_us"] = round(best["baseline"], 2)
            rows.append(row)
            print(json.dumps(row), flush=True)
    base = " baseline µs/item |" if a.baseline_bin else ""
    print(f"\n| work | pulso µs/item |{base} target | python-control µs/item | pulso faster by |")
    print("|---|---|" + ("---|" if a.baseline_bin else "") + "---|---|---|")
    for r in rows:
        b = f" {r['baseline_us']} |" if a.baseline_bin else ""
        t = f"<= {r['target_us']:g}" if r["target_us"] else "-"
        py = "-" if r["python_control_us"] is None else f"{r['python_control_us']}"
        sp = "-" if r["speedup"] is None else f"{r['speedup']}x (goal >= 100x)"
        print(f"| {r['what']} | {r['pulso_us']} |{b} {t} | {py} | {sp} |")

if __name__ == "__main__":
    main()
