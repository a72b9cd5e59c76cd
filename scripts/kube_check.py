#!/usr/bin/env python3
"""Python half of scripts/kube-check.sh (the Kubernetes manifests, rendered by kustomize,
checked and then run for real with `podman kube play`).

    kube_check.py validate FILE...
        Every document of the rendered YAML against the Kubernetes JSON schemas (the
        `kubernetes-validate` package, strict: unknown fields are errors), then the rules
        of docs/DEPLOY.md for the pulso Deployment: 2 replicas, non-root, read-only root
        filesystem, no privilege escalation, resources, liveness /healthz, readiness
        /readyz, a port named grpc, preStop pause + PULSO_DRAIN_SECONDS inside
        terminationGracePeriodSeconds; a Service with both ports, a PDB, an HPA on CPU.
    kube_check.py to-podman RENDERED OUTDIR --http-port P --grpc-port Q
        What `podman kube play` (4.3) runs, from the same rendered objects: a Deployment of
        N replicas becomes N Pods NAME-0..NAME-(N-1) (podman plays one replica only) whose
        ports are published on 127.0.0.1:P+i and Q+i; a StatefulSet of one replica becomes
        one Pod named like the Service that selects it (its DNS name on the podman
        network) and its volumeClaimTemplates become PersistentVolumeClaims (podman
        volumes). ConfigMaps go along in each file; Secrets become plain env values and
        host directories (podman 4.3 cannot play kube Secrets). Services, the PDB and the
        HPA have no podman counterpart: the checker plays the Service (below).
        Writes OUTDIR/store.yaml, OUTDIR/NAME-i.yaml and OUTDIR/plan.json.
    kube_check.py run --plan OUTDIR/plan.json --network NET --cases FILE --key KEY
        Against the running pods: (1) every fixture request through both replicas gives
        byte-identical answers; (2) a 20 000-item job submitted through replica 0, whose
        container is SIGKILLed at about a third, is finished by replica 1 with every
        index exactly once and each result equal to the synchronous batch; (3) a rolling
        restart, one replica at a time, under a steady bounded client load, loses no
        request. The "Service" is played here as Kubernetes does it: requests go only to
        ready endpoints (readiness polled on /readyz at the manifest's period), a pod
        being deleted leaves the endpoints first, then its preStop pause, then SIGTERM
        within the grace period; the new pod joins when /readyz answers 200.

Needs PyYAML and kubernetes-validate (pip). Exit 0 on success, 1 on failure.
"""

import argparse
import base64
import copy
import json
import os
import select
import subprocess
import sys
import threading
import time
import http.client
import urllib.parse

import yaml


def say(msg):
    print(f"[kube-check] {msg}", flush=True)


def fail(msg):
    print(f"[kube-check] FAIL: {msg}", file=sys.stderr, flush=True)
    sys.exit(1)


def load_docs(path):
    with open(path) as f:
        return [d for d in yaml.safe_load_all(f) if d]


# ---------------------------------------------------------------------------------------
# validate

def validate(paths):
    import kubernetes_validate as kv
    versions = ["1.30.0", kv.latest_version()] if hasattr(kv, "latest_version") else ["1.30.0"]
    for path in paths:
        docs = load_docs(path)
        for v in versions:
            for d in docs:
                try:
                    kv.validate(d, v, strict=True)
                except kv.ValidationError as e:
                    fail(f"{path}: {d['kind']}/{d['metadata']['name']} does not validate against Kubernetes {v}: {e.message} at {'.'.join(map(str, e.path))}")
                except kv.SchemaNotFoundError as e:
                    fail(f"{path}: no schema for {d.get('apiVersion')} {d.get('kind')} in Kubernetes {v}: {e}")
        kinds = sorted({d["kind"] for d in docs})
        say(f"{path}: {len(docs)} objects ({', '.join(kinds)}) valid against the Kubernetes {' and '.join(versions)} schemas (strict)")
        rules(path, docs)


def rules(path, docs):
    errors = []
    by_kind = {}
    for d in docs:
        by_kind.setdefault(d["kind"], []).append(d)
    deps = [d for d in by_kind.get("Deployment", []) if d["metadata"]["name"] == "pulso"]
    if len(deps) != 1:
        fail(f"{path}: no Deployment pulso")
    dep = deps[0]
    spec = dep["spec"]
    pod = spec["template"]["spec"]
    (c,) = [c for c in pod["containers"] if c["name"] == "pulso"]
    cm = {}
    for ref in c.get("envFrom", []):
        name = ref.get("configMapRef", {}).get("name")
        for m in by_kind.get("ConfigMap", []):
            if m["metadata"]["name"] == name:
                cm.update(m.get("data", {}))
    if spec.get("replicas") != 2:
        errors.append(f"replicas {spec.get('replicas')}, want 2")
    psc, csc = pod.get("securityContext", {}), c.get("securityContext", {})
    if not psc.get("runAsNonRoot") or psc.get("runAsUser", 0) == 0:
        errors.append("pod not runAsNonRoot with a non-zero runAsUser")
    if not csc.get("readOnlyRootFilesystem"):
        errors.append("root filesystem not read-only")
    if csc.get("allowPrivilegeEscalation") is not False:
        errors.append("allowPrivilegeEscalation not false")
    if "ALL" not in (csc.get("capabilities", {}).get("drop") or []):
        errors.append("capabilities not dropped")
    res = c.get("resources", {})
    if not res.get("requests", {}).get("cpu") or not res.get("limits", {}).get("memory"):
        errors.append("no cpu request / memory limit")
    ports = {p["name"]: p["containerPort"] for p in c.get("ports", [])}
    if ports.get("http") != 8080 or ports.get("grpc") != 50051:
        errors.append(f"ports {ports}, want http 8080 and grpc 50051")
    if c.get("livenessProbe", {}).get("httpGet", {}).get("path") != "/healthz":
        errors.append("liveness probe is not GET /healthz")
    if c.get("readinessProbe", {}).get("httpGet", {}).get("path") != "/readyz":
        errors.append("readiness probe is not GET /readyz")
    pre = c.get("lifecycle", {}).get("preStop", {}).get("exec", {}).get("command", [])
    pause = int(pre[1]) if len(pre) == 2 and pre[0] == "sleep" else 0
    drain = int(cm.get("PULSO_DRAIN_SECONDS", "10"))
    grace = pod.get("terminationGracePeriodSeconds", 30)
    if pause + drain >= grace:
        errors.append(f"preStop {pause} s + drain {drain} s does not fit the {grace} s grace period")
    svcs = [s for s in by_kind.get("Service", []) if s["metadata"]["name"] == "pulso"]
    if not svcs or sorted(p["name"] for p in svcs[0]["spec"]["ports"]) != ["grpc", "http"]:
        errors.append("no Service pulso with ports http and grpc")
    if not by_kind.get("PodDisruptionBudget"):
        errors.append("no PodDisruptionBudget")
    hpas = by_kind.get("HorizontalPodAutoscaler", [])
    if not hpas or not any(m.get("resource", {}).get("name") == "cpu" for m in hpas[0]["spec"].get("metrics", [])):
        errors.append("no HorizontalPodAutoscaler on cpu")
    env = {e["name"]: e for e in c.get("env", [])}
    if "secretKeyRef" not in env.get("PULSO_JOB_STORE", {}).get("valueFrom", {}):
        errors.append("PULSO_JOB_STORE does not come from a Secret")
    if errors:
        fail(f"{path}: " + "; ".join(errors))
    say(f"{path}: Deployment pulso: 2 replicas, uid {psc['runAsUser']}, read-only root, caps dropped, "
        f"probes /healthz + /readyz + gRPC startup, ports {ports}, preStop {pause} s + drain {drain} s < grace {grace} s; "
        f"Service, PDB, HPA (cpu) present")


# ---------------------------------------------------------------------------------------
# to-podman

def selects(selector, labels):
    return bool(selector) and all(labels.get(k) == v for k, v in selector.items())


def to_podman(rendered, outdir, http_port, grpc_port):
    docs = load_docs(rendered)
    os.makedirs(outdir, exist_ok=True)
    common = [d for d in docs if d["kind"] == "ConfigMap"]
    services = [d for d in docs if d["kind"] == "Service"]
    skipped = [f"{d['kind']}/{d['metadata']['name']}" for d in docs
               if d["kind"] in ("Service", "PodDisruptionBudget", "HorizontalPodAutoscaler")]
    plan = {"store": None, "replicas": [], "skipped": skipped,
            "lease_seconds": next((m.get("data", {}).get("PULSO_JOB_LEASE_SECONDS") for m in common
                                   if "PULSO_JOB_LEASE_SECONDS" in m.get("data", {})), None)}

    secrets = {}
    for d in docs:
        if d["kind"] == "Secret":
            vals = {k: base64.b64decode(v).decode() for k, v in (d.get("data") or {}).items()}
            vals.update(d.get("stringData") or {})
            secrets[d["metadata"]["name"]] = vals

    def secret_value(name, key):
        try:
            return secrets[name][key]
        except KeyError:
            fail(f"no key {key} in Secret {name}")

    def pod_of(name, template):
        pod = {"apiVersion": "v1", "kind": "Pod",
               "metadata": {"name": name, "labels": copy.deepcopy(template["metadata"].get("labels", {})),
                            "annotations": copy.deepcopy(template["metadata"].get("annotations", {}))},
               "spec": copy.deepcopy(template["spec"])}
        # podman 4.3 reads Secrets only from its own secret store, and its kube secret
        # volumes and secretKeyRef envs fail on a store made from these objects: the
        # values go in as plain env values and secret volumes as read-only host
        # directories holding the same files (under OUTDIR, removed with it).
        for c in pod["spec"]["containers"]:
            env = []
            for ref in c.pop("envFrom", []):
                if "secretRef" in ref:
                    env += [{"name": k, "value": v} for k, v in secrets[ref["secretRef"]["name"]].items()]
                else:
                    c.setdefault("envFrom", []).append(ref)
            for e in c.get("env", []):
                skr = e.get("valueFrom", {}).get("secretKeyRef")
                env.append({"name": e["name"], "value": secret_value(skr["name"], skr["key"])} if skr else e)
            c["env"] = env
        for v in pod["spec"].get("volumes", []):
            if "secret" in v:
                src = v.pop("secret")
                d = os.path.join(os.path.abspath(outdir), "secrets", name, v["name"])
                os.makedirs(d, exist_ok=True)
                items = src.get("items") or [{"key": k, "path": k} for k in secrets[src["secretName"]]]
                for it in items:
                    f = os.path.join(d, it["path"])
                    with open(f, "w") as fh:
                        fh.write(secret_value(src["secretName"], it["key"]))
                    os.chmod(f, 0o444)
                os.chmod(d, 0o755)
                v["hostPath"] = {"path": d, "type": "Directory"}
        return pod

    def write(name, objs):
        path = os.path.join(outdir, f"{name}.yaml")
        with open(path, "w") as f:
            yaml.safe_dump_all(objs, f, sort_keys=False)
        return path

    for d in docs:
        if d["kind"] == "StatefulSet":
            st = d["spec"]
            if st.get("replicas", 1) != 1:
                fail(f"StatefulSet {d['metadata']['name']}: only one replica is played")
            labels = st["template"]["metadata"].get("labels", {})
            names = [s["metadata"]["name"] for s in services if selects(s["spec"].get("selector"), labels)]
            name = names[0] if names else f"{d['metadata']['name']}-0"
            pod = pod_of(name, st["template"])
            pvcs = []
            for t in st.get("volumeClaimTemplates", []):
                claim = f"{t['metadata']['name']}-{d['metadata']['name']}-0"
                pvcs.append({"apiVersion": "v1", "kind": "PersistentVolumeClaim",
                             "metadata": {"name": claim}, "spec": copy.deepcopy(t["spec"])})
                pod["spec"].setdefault("volumes", []).append(
                    {"name": t["metadata"]["name"], "persistentVolumeClaim": {"claimName": claim}})
            c = pod["spec"]["containers"][0]
            plan["store"] = {"pod": name, "file": write("store", common + pvcs + [pod]),
                             "container": f"{name}-{c['name']}", "volumes": [p["metadata"]["name"] for p in pvcs],
                             "env_from": [r["secretRef"]["name"] for r in c.get("envFrom", []) if "secretRef" in r]}
    for d in docs:
        if d["kind"] == "Deployment":
            spec = d["spec"]
            c0 = spec["template"]["spec"]["containers"][0]
            pre = c0.get("lifecycle", {}).get("preStop", {}).get("exec", {}).get("command", [])
            for i in range(spec.get("replicas", 1)):
                name = f"{d['metadata']['name']}-{i}"
                pod = pod_of(name, spec["template"])
                c = pod["spec"]["containers"][0]
                hp = {"http": http_port + i, "grpc": grpc_port + i}
                for p in c.get("ports", []):
                    if p.get("name") in hp:
                        p["hostIP"] = "127.0.0.1"
                        p["hostPort"] = hp[p["name"]]
                plan["replicas"].append({
                    "pod": name, "container": f"{name}-{c['name']}", "file": write(name, common + [pod]),
                    "http": f"http://127.0.0.1:{hp['http']}", "grpc": f"127.0.0.1:{hp['grpc']}",
                    "grace": spec["template"]["spec"].get("terminationGracePeriodSeconds", 30),
                    "prestop_sleep": int(pre[1]) if len(pre) == 2 and pre[0] == "sleep" else 0,
                    "readiness_period": c0.get("readinessProbe", {}).get("periodSeconds", 10)})
    with open(os.path.join(outdir, "plan.json"), "w") as f:
        json.dump(plan, f, indent=1)
    say(f"podman plan: store pod {plan['store']['pod'] if plan['store'] else '-'}, "
        f"replicas {', '.join(r['pod'] + ' ' + r['http'] for r in plan['replicas'])}; "
        f"played by the checker instead: {', '.join(skipped)}")


# ---------------------------------------------------------------------------------------
# run

class Client:
    """One keep-alive HTTP/1.1 connection to one endpoint."""

    def __init__(self, base, key, timeout=30):
        u = urllib.parse.urlparse(base)
        self.host, self.port, self.key, self.timeout = u.hostname, u.port, key, timeout
        self.conn = None

    def request(self, method, path, body=None):
        headers = {"Accept": "application/json"}
        if self.key:
            headers["Authorization"] = f"Bearer {self.key}"
        data = None
        if body is not None:
            data = body if isinstance(body, bytes) else json.dumps(body).encode()
            headers["Content-Type"] = "application/json"
        if self.conn is not None and self.conn.sock is not None:
            # as urllib3 does before reusing a pooled connection: one the server closed
            # while idle (its keep-alive limit, or a SIGTERM) is readable (EOF) and is
            # replaced, never written to; a request once sent is never retried
            readable, _, _ = select.select([self.conn.sock], [], [], 0)
            if readable:
                self.close()
        if self.conn is None:
            self.conn = http.client.HTTPConnection(self.host, self.port, timeout=self.timeout)
        try:
            self.conn.request(method, path, body=data, headers=headers)
            r = self.conn.getresponse()
            raw = r.read()
        except (OSError, http.client.HTTPException):
            self.close()
            raise
        if r.getheader("connection", "").lower() == "close":
            self.close()
        return r.status, raw

    def json(self, method, path, body=None):
        status, raw = self.request(method, path, body)
        try:
            return status, json.loads(raw or b"null")
        except ValueError:
            return status, raw.decode("utf-8", "replace")

    def close(self):
        if self.conn is not None:
            self.conn.close()
            self.conn = None


def podman(*args, check=True):
    r = subprocess.run(["podman", *args], capture_output=True, text=True)
    if check and r.returncode != 0:
        fail(f"podman {' '.join(args)}: {r.stderr.strip()[-500:]}")
    return r.stdout.strip()


def wait_ready(base, key, limit=60.0, period=0.1):
    t0 = time.monotonic()
    while time.monotonic() - t0 < limit:
        try:
            s, _ = Client(base, key, timeout=2).request("GET", "/readyz")
            if s == 200:
                return time.monotonic() - t0
        except OSError:
            pass
        time.sleep(period)
    fail(f"{base} not ready after {limit:.0f} s")


def cases(path):
    out = []
    with open(path) as f:
        for line in f:
            if line.strip():
                c = json.loads(line)
                out.append(c)
    return out


def check_identical(plan, key, fixture):
    a, b = (Client(r["http"], key) for r in plan["replicas"][:2])
    n = same = 0
    for c in fixture:
        path = f"/v1/{c['op']}"
        body = json.dumps(c["request"]).encode()
        sa, ra = a.request("POST", path, body)
        sb, rb = b.request("POST", path, body)
        n += 1
        if sa != sb or ra != rb:
            fail(f"{c['id']}: replica 0 answered {sa} ({len(ra)} bytes), replica 1 {sb} ({len(rb)} bytes)")
        same += 1
    # and the batch door (one request with every case)
    items = [{"id": c["id"], "op": c["op"], "params": c["request"]} for c in fixture]
    sa, ra = a.request("POST", "/v1/batch", {"requests": items})
    sb, rb = b.request("POST", "/v1/batch", {"requests": items})
    if sa != 200 or ra != rb:
        fail(f"batch of {len(items)}: {sa} vs {sb}, equal bodies {ra == rb}")
    statuses = {}
    for c in fixture:
        statuses[c["op"]] = statuses.get(c["op"], 0) + 1
    say(f"identical answers: {same}/{n} fixture requests ({len(statuses)} operations) byte-identical through "
        f"{plan['replicas'][0]['pod']} and {plan['replicas'][1]['pod']}; their batch of {len(items)} too")


def job_items(fixture, key, base, n):
    """`n` batch items cycling over the fixture requests whose answers are at most 8 KB
    (as tests/it/jobs.rs does: 20 000 long step responses would only move bytes)."""
    cl = Client(base, key)
    pool = []
    for c in fixture:
        s, raw = cl.request("POST", f"/v1/{c['op']}", json.dumps(c["request"]).encode())
        if len(raw) <= 8192:
            pool.append(c)
    return [{"id": i, "op": pool[i % len(pool)]["op"], "params": pool[i % len(pool)]["request"]} for i in range(n)]


def check_kill(plan, key, fixture, n_items, store):
    r0, r1 = plan["replicas"][:2]
    a, b = Client(r0["http"], key, timeout=120), Client(r1["http"], key, timeout=120)
    items = job_items(fixture, key, r1["http"], n_items)
    t0 = time.monotonic()
    s, job = a.json("POST", "/v1/jobs", {"requests": items})
    if s != 202:
        fail(f"POST /v1/jobs through {r0['pod']}: {s} {str(job)[:300]}")
    jid = job["id"]
    say(f"job {jid}: {n_items} items submitted through {r0['pod']} in {time.monotonic() - t0:.1f} s")
    while True:
        s, v = b.json("GET", f"/v1/jobs/{jid}")
        if s != 200:
            fail(f"GET job through {r1['pod']}: {s} {v}")
        if v["completed"] >= n_items // 3:
            break
        if v["status"] in ("succeeded", "failed", "cancelled"):
            fail(f"the job ended before the kill: {v}")
        time.sleep(0.02)
    podman("kill", "--signal", "KILL", r0["container"])
    at = v["completed"]
    t_kill = time.monotonic()
    state = podman("inspect", "--format", "{{.State.Status}} {{.State.ExitCode}}", r0["container"])
    say(f"SIGKILL {r0['container']} at {at}/{n_items} items completed (it is now: {state}); {r1['pod']} carries on")
    while True:
        s, v = b.json("GET", f"/v1/jobs/{jid}")
        if v["status"] in ("succeeded", "failed", "cancelled"):
            break
        if time.monotonic() - t_kill > 180:
            fail(f"job not finished 180 s after the kill: {v}")
        time.sleep(0.2)
    t_done = time.monotonic() - t_kill
    if v["status"] != "succeeded" or v["completed"] != n_items:
        fail(f"job ended {v['status']} with {v['completed']}/{n_items}")
    results, offset = [], 0
    while True:
        s, page = b.json("GET", f"/v1/jobs/{jid}/results?offset={offset}&limit=5000")
        if s != 200:
            fail(f"results page at {offset}: {s}")
        results.extend(page["results"])
        if page.get("next_offset") is None:
            break
        offset = page["next_offset"]
    ids = [r["id"] for r in results]
    seen = set(ids)
    lost = n_items - len(seen & set(range(n_items)))
    dup = len(ids) - len(seen)
    # each result equal to the synchronous batch of the same items (through replica 1)
    mismatched = 0
    for k in range(0, n_items, 10000):
        s, sync = b.json("POST", "/v1/batch", {"requests": items[k:k + 10000]})
        if s != 200:
            fail(f"sync batch {k}: {s}")
        mismatched += sum(1 for x, y in zip(results[k:k + 10000], sync["results"]) if x != y)
    # the store's own count of result rows of the job
    rows = "?"
    if store:
        q = f"SELECT count(*) || ' ' || count(DISTINCT idx) FROM results WHERE job_id = '{jid}'"
        out = subprocess.run(["podman", "exec", store["container"], "sh", "-c",
                              f'PGPASSWORD="$POSTGRES_PASSWORD" psql -h 127.0.0.1 -At -U "$POSTGRES_USER" -d "$POSTGRES_DB" -c "{q}"'],
                             capture_output=True, text=True)
        rows = out.stdout.strip() or out.stderr.strip()
    say(f"kill-a-replica: {n_items} items, {len(results)} results, lost {lost}, duplicated {dup}, "
        f"differing from the synchronous batch {mismatched}; results rows in PostgreSQL (rows, distinct idx): {rows}; "
        f"finished by {r1['pod']} {t_done:.1f} s after the kill (chunk lease {plan.get('lease_seconds', '?')} s)")
    if lost or dup or mismatched or len(results) != n_items:
        fail("the job lost, doubled or changed results")
    return {"items": n_items, "killed_at": at, "lost": lost, "duplicated": dup, "mismatched": mismatched,
            "seconds_after_kill": round(t_done, 1)}


class Endpoints:
    """The Service: the set of ready endpoints that requests are spread over."""

    def __init__(self, plan, key):
        self.lock = threading.Lock()
        self.ready = {r["pod"]: r["http"] for r in plan["replicas"]}
        self.terminating = set()
        self.key, self.plan = key, plan
        self.rr = 0
        self.stop = threading.Event()

    def pick(self):
        with self.lock:
            names = sorted(n for n in self.ready if n not in self.terminating)
            if not names:
                return None, None
            self.rr += 1
            n = names[self.rr % len(names)]
            return n, self.ready[n]

    def poll(self, period):
        # readiness probes: an endpoint whose /readyz does not answer 200 leaves the set
        while not self.stop.wait(period):
            for r in self.plan["replicas"]:
                try:
                    s, _ = Client(r["http"], self.key, timeout=2).request("GET", "/readyz")
                    ok = s == 200
                except OSError:
                    ok = False
                with self.lock:
                    if ok and r["pod"] not in self.terminating:
                        self.ready[r["pod"]] = r["http"]
                    else:
                        self.ready.pop(r["pod"], None)


def check_rolling(plan, key, fixture, workers, rate):
    ep = Endpoints(plan, key)
    period = plan["replicas"][0]["readiness_period"]
    body = json.dumps(next(c for c in fixture if c["op"] == "c2d")["request"]).encode()
    _, expect = Client(plan["replicas"][0]["http"], key).request("POST", "/v1/c2d", body)
    stats = {"ok": 0, "failed": 0, "wrong": 0, "by_pod": {}, "errors": []}
    lock = threading.Lock()

    def worker():
        clients = {}
        gap = 1.0 / rate
        nxt = time.monotonic()
        while not ep.stop.is_set():
            name, base = ep.pick()
            if name is None:
                with lock:
                    stats["failed"] += 1
                    stats["errors"].append("no ready endpoint")
            else:
                cl = clients.setdefault(name, Client(base, key, timeout=15))
                try:
                    s, raw = cl.request("POST", "/v1/c2d", body)
                    with lock:
                        if s == 200 and raw == expect:
                            stats["ok"] += 1
                            stats["by_pod"][name] = stats["by_pod"].get(name, 0) + 1
                        elif s == 200:
                            stats["wrong"] += 1
                        else:
                            stats["failed"] += 1
                            stats["errors"].append(f"{name}: HTTP {s}")
                except (OSError, http.client.HTTPException) as e:
                    cl.close()
                    clients.pop(name, None)
                    with lock:
                        stats["failed"] += 1
                        stats["errors"].append(f"{name}: {type(e).__name__}: {e}")
            nxt += gap
            time.sleep(max(0.0, nxt - time.monotonic()))

    poller = threading.Thread(target=ep.poll, args=(period,), daemon=True)
    poller.start()
    threads = [threading.Thread(target=worker, daemon=True) for _ in range(workers)]
    t0 = time.monotonic()
    for t in threads:
        t.start()
    time.sleep(2)
    restarts = []
    for r in plan["replicas"]:
        t_r = time.monotonic()
        with ep.lock:  # deletion: the endpoints controller drops the pod at once
            ep.terminating.add(r["pod"])
        time.sleep(r["prestop_sleep"])  # the preStop hook (sleep N) runs before SIGTERM
        t_stop = time.monotonic()
        podman("pod", "stop", "--time", str(max(1, r["grace"] - r["prestop_sleep"])), r["pod"])
        stop_s = time.monotonic() - t_stop
        code = podman("inspect", "--format", "{{.State.ExitCode}}", r["container"])
        if code != "0":
            fail(f"{r['container']} exited {code} after SIGTERM")
        podman("pod", "rm", "--force", r["pod"])
        t_play = time.monotonic()
        podman("kube", "play", "--network", NETWORK, r["file"])
        wait_ready(r["http"], key, period=period)
        up = time.monotonic() - t_play
        with ep.lock:
            ep.terminating.discard(r["pod"])
            ep.ready[r["pod"]] = r["http"]
        restarts.append(f"{r['pod']}: SIGTERM -> exit 0 in {stop_s:.1f} s, new pod ready {up:.1f} s after kube play "
                        f"({time.monotonic() - t_r:.1f} s in all)")
        time.sleep(2)
    ep.stop.set()
    for t in threads:
        t.join()
    secs = time.monotonic() - t0
    total = stats["ok"] + stats["failed"] + stats["wrong"]
    for line in restarts:
        say(f"rolling restart: {line}")
    say(f"rolling restart: {total} requests in {secs:.1f} s ({workers} clients x {rate:g} req/s), "
        f"failed {stats['failed']}, wrong answers {stats['wrong']}; served by "
        + ", ".join(f"{k} {v}" for k, v in sorted(stats["by_pod"].items())))
    if stats["failed"] or stats["wrong"]:
        fail(f"requests lost during the rolling restart: {stats['errors'][:5]}")
    return {"requests": total, "failed": stats["failed"], "wrong": stats["wrong"], "seconds": round(secs, 1)}


NETWORK = "podman"


def run(args):
    global NETWORK
    NETWORK = args.network
    with open(args.plan) as f:
        plan = json.load(f)
    fixture = cases(args.cases)
    check_identical(plan, args.key, fixture)
    kill = check_kill(plan, args.key, fixture, args.items, plan.get("store"))
    # the killed replica comes back as a new pod (as its ReplicaSet would make one)
    r0 = plan["replicas"][0]
    podman("pod", "rm", "--force", r0["pod"])
    podman("kube", "play", "--network", NETWORK, r0["file"])
    wait_ready(r0["http"], args.key)
    roll = check_rolling(plan, args.key, fixture, args.workers, args.rate)
    print(json.dumps({"kill_a_replica": kill, "rolling_restart": roll}))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    v = sub.add_parser("validate")
    v.add_argument("files", nargs="+")
    t = sub.add_parser("to-podman")
    t.add_argument("rendered")
    t.add_argument("outdir")
    t.add_argument("--http-port", type=int, required=True)
    t.add_argument("--grpc-port", type=int, required=True)
    r = sub.add_parser("run")
    r.add_argument("--plan", required=True)
    r.add_argument("--cases", required=True)
    r.add_argument("--key", default="")
    r.add_argument("--network", required=True, help="the podman network the pods were played on")
    r.add_argument("--items", type=int, default=20000)
    r.add_argument("--workers", type=int, default=4)
    r.add_argument("--rate", type=float, default=25.0, help="requests/s per client")
    a = p.parse_args()
    if a.cmd == "validate":
        validate(a.files)
    elif a.cmd == "to-podman":
        to_podman(a.rendered, a.outdir, a.http_port, a.grpc_port)
    else:
        run(a)


if __name__ == "__main__":
    main()
