#!/usr/bin/env python3
"""Sends every fixture request through both doors of pulso and diffs the answers.

For each case of a fixtures file (JSON lines with "id", "op", "request"), the request body
is turned into the op's gRPC request message with json_format.ParseDict (protobuf's
canonical JSON mapping: the proto messages mirror the JSON contract field for field), sent
to pulso.v1.AnalysisService/<Op>, and the answer turned back into a dict with
MessageToDict(preserving_proto_field_name=True); the same body is POSTed to
HTTP /v1/<op>. Both answers are compared field by field: numbers within --rtol relative
(default 1e-12), an absent proto field equal to JSON null / [] / {} / false / 0 / "", and
a non-finite proto number ("Infinity", "NaN") equal to JSON null (serde_json writes
non-finite numbers as null). Errors must agree too: the gRPC status code that the HTTP
problem's "code" maps to, the message, and (when grpcio-status is installed) the
BadRequest field pointer against the problem's "field". Then every case once more through
Batch and POST /v1/batch, a few plots through Plot and POST /v1/plot/{kind} (the same SVG
bytes, or the same error), and the gRPC health (grpc.health.v1.Health/Check) and reflection
(list services) from Python.

Without --http only the gRPC half runs (every call must succeed or fail cleanly, health must
be SERVING, reflection must list pulso.v1.AnalysisService).

Needs `pip install grpcio grpcio-tools` (optionally grpcio-status for field pointers);
the stubs are generated from proto/ into a temporary directory at run time.

    python scripts/grpc_crosscheck.py --grpc 127.0.0.1:50051 --http http://127.0.0.1:8080 \
        --cases tests/fixtures/public.jsonl

Exits 0 when everything agrees, 1 on any mismatch, 2 when a door cannot be reached.
"""

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import urllib.error
import urllib.request

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PROTO_DIR = os.path.join(REPO, "proto")

# op name (batch "op", URL segment) -> (RPC method, request message name)
OPS = {
    "c2d": ("C2d", "C2dRequest"),
    "feedback": ("Feedback", "FeedbackRequest"),
    "margins": ("Margins", "MarginsRequest"),
    "step": ("Step", "StepRequest"),
    "analyze": ("Analyze", "AnalyzeRequest"),
    "frequency": ("Frequency", "FrequencyRequest"),
    "simulate": ("Simulate", "SimulateRequest"),
    "steady_state": ("SteadyState", "SteadyStateRequest"),
}

# plot kind -> the PlotRequest oneof member holding its analysis request
PLOT_FIELDS = {"step": "step", "response": "simulate", "bode": "frequency",
               "nyquist": "frequency", "pzmap": "analyze"}

# Plot vs POST /v1/plot/{kind}: (kind, HTTP body); the last one is an error (its pointer)
PLOT_CASES = [
    ("step", {"system": {"expr": "5*exp(-1.3*s)/(s+3)^2"}, "t_final": 8,
              "plot": {"c2d": {"ts": 1, "method": "pulse"}, "width": 640, "height": 400}}),
    ("bode", {"system": {"num": [25], "den": [1, 10, 10, 10]}, "plot": {"c2d": {"ts": 0.2}}}),
    ("nyquist", {"system": {"expr": "2/(s*(s+1))"}, "n_points": 300}),
    ("pzmap", {"system": {"expr": "(z-0.5)/((z-0.2)*(z^2-z+0.5))", "ts": 0.1},
               "plot": {"title": "G(z)"}}),
    ("response", {"system": {"expr": "0.5/(z-0.5)", "ts": 0.5},
                  "input": {"kind": "ramp", "amplitude": 2}, "n_points": 20,
                  "initial": {"output": [1]}}),
    ("response", {"system": {"expr": "1/(s^2+s+1)"}, "input": {"kind": "sine", "frequency": 2},
                  "t_final": 10}),
    ("step", {"system": {"expr": "1/(s+"}, "plot": {"width": 640}}),
]

# the contract's error codes (HTTP problem "code") -> gRPC status code names
ERROR_CODES = {
    "invalid_argument": "INVALID_ARGUMENT",
    "out_of_range": "OUT_OF_RANGE",
    "not_found": "NOT_FOUND",
    "already_exists": "ALREADY_EXISTS",
    "resource_exhausted": "RESOURCE_EXHAUSTED",
    "payload_too_large": "RESOURCE_EXHAUSTED",
    "unsupported_media_type": "INVALID_ARGUMENT",
    "unauthenticated": "UNAUTHENTICATED",
    "unavailable": "UNAVAILABLE",
    "deadline_exceeded": "DEADLINE_EXCEEDED",
    "request_timeout": "DEADLINE_EXCEEDED",
    "unimplemented": "UNIMPLEMENTED",
    "internal": "INTERNAL",
}

# Wire-compatible subsets of grpc/health/v1/health.proto and grpc/reflection/v1/reflection.proto
# (same packages, names and field numbers; unknown fields are skipped by protobuf), so that no
# grpcio-health-checking / grpcio-reflection install is needed. They are compiled from files
# under pulso_wire/ (the Python module path follows the file path, and "grpc" is taken by
# grpcio itself); the proto packages, and so the RPC paths, are the real ones.
HEALTH_PROTO = """
syntax = "proto3";
package grpc.health.v1;
message HealthCheckRequest { string service = 1; }
message HealthCheckResponse {
  enum ServingStatus { UNKNOWN = 0; SERVING = 1; NOT_SERVING = 2; SERVICE_UNKNOWN = 3; }
  ServingStatus status = 1;
}
service Health { rpc Check(HealthCheckRequest) returns (HealthCheckResponse); }
"""
REFLECTION_PROTO = """
syntax = "proto3";
package grpc.reflection.v1;
message ServerReflectionRequest {
  string host = 1;
  oneof message_request { string file_containing_symbol = 4; string list_services = 7; }
}
message ServiceResponse { string name = 1; }
message ListServiceResponse { repeated ServiceResponse service = 1; }
message ErrorResponse { int32 error_code = 1; string error_message = 2; }
message ServerReflectionResponse {
  string valid_host = 1;
  oneof message_response {
    ListServiceResponse list_services_response = 6;
    ErrorResponse error_response = 7;
  }
}
service ServerReflection {
  rpc ServerReflectionInfo(stream ServerReflectionRequest) returns (stream ServerReflectionResponse);
}
"""


def generate_stubs(out_dir):
    """Compiles proto/ (and the health/reflection subsets) into out_dir, on sys.path."""
    extra = os.path.join(out_dir, "_proto")
    for rel, text in (("pulso_wire/health.proto", HEALTH_PROTO),
                      ("pulso_wire/reflection.proto", REFLECTION_PROTO)):
        path = os.path.join(extra, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w") as f:
            f.write(text)
    protos = []
    for root, _dirs, files in os.walk(PROTO_DIR):
        protos += [os.path.join(root, f) for f in files if f.endswith(".proto")]
    base = [sys.executable, "-m", "grpc_tools.protoc", "--python_out=" + out_dir,
            "--grpc_python_out=" + out_dir]
    subprocess.run(base + ["-I" + PROTO_DIR] + sorted(protos), check=True)
    subprocess.run(base + ["-I" + extra, os.path.join(extra, "pulso_wire/health.proto"),
                           os.path.join(extra, "pulso_wire/reflection.proto")], check=True)
    sys.path.insert(0, out_dir)


# ---------- comparison ----------

def is_default(v):
    """A value that an absent proto3 field stands for."""
    return v is None or v is False or v == 0 or v == "" or v == [] or v == {}


def as_number(v):
    """A number, or None (bools are not numbers; proto JSON writes 64-bit ints and
    non-finite doubles as strings)."""
    if isinstance(v, bool):
        return None
    if isinstance(v, (int, float)):
        return float(v)
    if isinstance(v, str):
        if v in ("Infinity", "-Infinity", "NaN"):
            return float(v.replace("Infinity", "inf").replace("NaN", "nan"))
        try:
            return float(int(v))
        except ValueError:
            return None
    return None


def compare(grpc_v, http_v, path, rtol, out):
    """Appends to out a line per difference between the gRPC and HTTP values at path."""
    if isinstance(grpc_v, dict) and isinstance(http_v, dict):
        for k in sorted(set(grpc_v) | set(http_v)):
            p = f"{path}/{k}"
            if k not in grpc_v:
                if not is_default(http_v[k]):
                    out.append(f"{p}: absent over gRPC, {json.dumps(http_v[k])[:80]} over HTTP")
            elif k not in http_v:
                out.append(f"{p}: {json.dumps(grpc_v[k])[:80]} over gRPC, absent over HTTP")
            else:
                compare(grpc_v[k], http_v[k], p, rtol, out)
        return
    if isinstance(grpc_v, list) and isinstance(http_v, list):
        if len(grpc_v) != len(http_v):
            out.append(f"{path}: {len(grpc_v)} items over gRPC, {len(http_v)} over HTTP")
            return
        for i, (a, b) in enumerate(zip(grpc_v, http_v)):
            compare(a, b, f"{path}/{i}", rtol, out)
        return
    if isinstance(grpc_v, dict) and http_v is None and not grpc_v:
        return
    a, b = as_number(grpc_v), as_number(http_v)
    if a is not None and http_v is None and not math.isfinite(a):
        return  # serde_json writes a non-finite number as null
    if a is not None and b is not None:
        if a == b or (math.isnan(a) and math.isnan(b)):
            return
        if abs(a - b) <= rtol * max(abs(a), abs(b)):
            return
        out.append(f"{path}: {grpc_v!r} over gRPC, {http_v!r} over HTTP")
        return
    if grpc_v != http_v and not (is_default(grpc_v) and is_default(http_v)):
        out.append(f"{path}: {json.dumps(grpc_v)[:80]} over gRPC, {json.dumps(http_v)[:80]} over HTTP")


# ---------- the two doors ----------

def rows_form(system):
    """A JSON system with state-space matrices as the proto's Row messages."""
    if not isinstance(system, dict):
        return system
    s = dict(system)
    for k in ("a", "b", "c", "d"):
        if k not in s or s[k] is None:
            continue
        m = s[k]
        if not isinstance(m, list):
            m = [[m]]
        elif m and not isinstance(m[0], list):
            m = [[x] for x in m] if k == "b" else [m]
        s[k] = [{"values": r} for r in m]
    return s


def grpc_body(body):
    """The JSON body in the form ParseDict takes (only state-space matrices differ)."""
    if not isinstance(body, dict):
        return body
    b = dict(body)
    for k in ("system", "plant", "controller", "sensor"):
        if k in b:
            b[k] = rows_form(b[k])
    return b


class GrpcDoor:
    def __init__(self, addr, timeout):
        import grpc
        from google.protobuf import json_format
        from pulso.v1 import analysis_pb2, analysis_pb2_grpc
        self.grpc, self.json_format, self.pb = grpc, json_format, analysis_pb2
        self.timeout = timeout
        self.channel = grpc.insecure_channel(addr)
        self.stub = analysis_pb2_grpc.AnalysisServiceStub(self.channel)
        try:
            from grpc_status import rpc_status
            from google.rpc import error_details_pb2
            self.rpc_status, self.details_pb2 = rpc_status, error_details_pb2
        except ImportError:
            self.rpc_status = self.details_pb2 = None

    def wait_ready(self):
        self.grpc.channel_ready_future(self.channel).result(timeout=self.timeout)

    def error(self, e):
        """(code name, message, field pointer or None) of an RpcError."""
        field = None
        if self.rpc_status is not None:
            status = self.rpc_status.from_call(e)
            for d in (status.details if status else []):
                br = self.details_pb2.BadRequest()
                if d.Unpack(br) and br.field_violations:
                    field = br.field_violations[0].field
        return {"code": e.code().name, "message": e.details(), "field": field}

    def call(self, op, body):
        """('ok', answer dict) or ('error', {code, message, field}); ParseError if the body
        does not map onto the request message."""
        method, req_name = OPS[op]
        req = self.json_format.ParseDict(grpc_body(body), getattr(self.pb, req_name)())
        try:
            resp = getattr(self.stub, method)(req, timeout=self.timeout)
        except self.grpc.RpcError as e:
            return "error", self.error(e)
        return "ok", self.json_format.MessageToDict(resp, preserving_proto_field_name=True)

    def plot(self, kind, body):
        """('ok', SVG text) or ('error', {code, message, field}) of Plot for the HTTP body of
        POST /v1/plot/{kind} (the analysis request with "plot")."""
        b = dict(body)
        plot = b.pop("plot", None)
        msg = {"kind": kind, PLOT_FIELDS[kind]: grpc_body(b)}
        if plot is not None:
            msg["plot"] = plot
        req = self.json_format.ParseDict(msg, self.pb.PlotRequest())
        try:
            resp = self.stub.Plot(req, timeout=self.timeout)
        except self.grpc.RpcError as e:
            return "error", self.error(e)
        return "ok", resp.svg.decode("utf-8")

    def batch(self, lines):
        """Batch of the JSON lines (params travel as a Struct: the JSON as it is)."""
        req = self.json_format.ParseDict(
            {"requests": lines},
            self.pb.BatchRequest())
        resp = self.stub.Batch(req, timeout=self.timeout * max(1, len(lines) // 10))
        return self.json_format.MessageToDict(resp, preserving_proto_field_name=True)

    def health(self, service=""):
        from pulso_wire import health_pb2, health_pb2_grpc
        stub = health_pb2_grpc.HealthStub(self.channel)
        r = stub.Check(health_pb2.HealthCheckRequest(service=service), timeout=self.timeout)
        return health_pb2.HealthCheckResponse.ServingStatus.Name(r.status)

    def services(self):
        from pulso_wire import reflection_pb2, reflection_pb2_grpc
        stub = reflection_pb2_grpc.ServerReflectionStub(self.channel)
        reqs = iter([reflection_pb2.ServerReflectionRequest(list_services="")])
        for r in stub.ServerReflectionInfo(reqs, timeout=self.timeout):
            if r.HasField("error_response"):
                raise RuntimeError(r.error_response.error_message)
            return [s.name for s in r.list_services_response.service]
        return []


class HttpDoor:
    def __init__(self, base, timeout):
        self.base = base.rstrip("/")
        self.timeout = timeout

    def post(self, path, body):
        """(HTTP status, parsed JSON body or None, raw text)."""
        data = json.dumps(body).encode()
        req = urllib.request.Request(self.base + path, data=data, method="POST", headers={
            "Content-Type": "application/json", "Accept": "application/json"})
        try:
            with urllib.request.urlopen(req, timeout=self.timeout) as r:
                status, raw = r.status, r.read()
        except urllib.error.HTTPError as e:
            status, raw = e.code, e.read()
        text = raw.decode("utf-8", "replace")
        try:
            return status, json.loads(text), text
        except ValueError:
            return status, None, text

    def call(self, op, body):
        status, doc, text = self.post(f"/v1/{op}", body)
        if 200 <= status < 300 and isinstance(doc, dict):
            return "ok", doc
        if isinstance(doc, dict) and "code" in doc:
            return "error", {"code": ERROR_CODES.get(doc.get("code"), str(doc.get("code")).upper()),
                             "message": doc.get("detail", doc.get("message")),
                             "field": doc.get("field"), "status": status}
        return "error", {"code": f"HTTP {status}", "message": text[:200], "field": None,
                         "status": status}


def compare_errors(g, h, out, have_fields):
    if g["code"] != h["code"]:
        out.append(f"error code: {g['code']} over gRPC, {h['code']} over HTTP")
    # the gRPC status message is "<field>: <detail>" when the error names a field
    expected = f"{h['field']}: {h['message']}" if h["field"] else h["message"]
    if g["message"] != expected:
        out.append(f"error message: {g['message']!r} over gRPC, {h['message']!r} over HTTP")
    if have_fields and (g["field"] or None) != (h["field"] or None):
        out.append(f"error field: {g['field']!r} over gRPC, {h['field']!r} over HTTP")


def load_cases(path):
    cases = []
    with open(path) as f:
        for n, line in enumerate(f, 1):
            if line.strip():
                try:
                    cases.append(json.loads(line))
                except ValueError as e:
                    sys.exit(f"{path}:{n}: not JSON: {e}")
    return cases


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--grpc", required=True, help="host:port of the gRPC listener")
    ap.add_argument("--http", help="base URL of the HTTP listener (omit: gRPC half only)")
    ap.add_argument("--cases", default=os.path.join(REPO, "tests/fixtures/public.jsonl"))
    ap.add_argument("--rtol", type=float, default=1e-12, help="relative tolerance of numbers")
    ap.add_argument("--timeout", type=float, default=30.0, help="seconds per call")
    ap.add_argument("--no-batch", action="store_true", help="skip the Batch vs /v1/batch check")
    ap.add_argument("-v", "--verbose", action="store_true", help="print every case")
    args = ap.parse_args()

    try:
        import grpc  # noqa: F401
        import grpc_tools  # noqa: F401
    except ImportError:
        sys.exit("needs: pip install grpcio grpcio-tools")

    cases = load_cases(args.cases)
    failures, agreed, skipped = [], 0, 0
    with tempfile.TemporaryDirectory(prefix="pulso-stubs-") as tmp:
        generate_stubs(tmp)
        from google.protobuf.json_format import ParseError
        g = GrpcDoor(args.grpc, args.timeout)
        try:
            g.wait_ready()
        except Exception as e:  # grpc.FutureTimeoutError
            print(f"cannot reach gRPC at {args.grpc}: {e!r}", file=sys.stderr)
            return 2
        h = HttpDoor(args.http, args.timeout) if args.http else None
        if h is not None:
            try:
                h.post("/v1/c2d", {})
            except OSError as e:
                print(f"cannot reach HTTP at {args.http}: {e}", file=sys.stderr)
                return 2

        # health and reflection
        for name in ("", "pulso.v1.AnalysisService"):
            try:
                st = g.health(name)
            except g.grpc.RpcError as e:
                st = f"{e.code().name}: {e.details()}"
            if st != "SERVING":
                failures.append(f"health {name or '(server)'}: {st}")
        try:
            names = g.services()
            if "pulso.v1.AnalysisService" not in names:
                failures.append(f"reflection lists {names}, not pulso.v1.AnalysisService")
        except Exception as e:
            failures.append(f"reflection: {e!r}")

        # every case through both doors
        for case in cases:
            cid, op, body = case.get("id"), case.get("op"), case.get("request")
            if op not in OPS:
                skipped += 1
                print(f"skip {cid}: op {op!r} has no unary RPC")
                continue
            diffs = []
            try:
                gk, gv = g.call(op, body)
            except ParseError as e:
                failures.append(f"{cid}: the request does not map onto {OPS[op][1]}: {e}")
                continue
            if h is None:
                if gk == "error" and gv["code"] in ("INTERNAL", "UNKNOWN", "UNAVAILABLE"):
                    diffs.append(f"gRPC failed: {gv}")
            else:
                hk, hv = h.call(op, body)
                if gk != hk:
                    diffs.append(f"gRPC {gk} ({gv.get('code', '') if gk == 'error' else 'answer'}), "
                                 f"HTTP {hk} ({hv.get('code', '') if hk == 'error' else 'answer'}): "
                                 f"{(gv if gk == 'error' else hv).get('message')}")
                elif gk == "ok":
                    compare(gv, hv, "", args.rtol, diffs)
                else:
                    compare_errors(gv, hv, diffs, g.rpc_status is not None)
            if diffs:
                failures.append(f"{cid} ({op}):\n    " + "\n    ".join(diffs[:20]))
            else:
                agreed += 1
            if args.verbose:
                print(f"{'ok  ' if not diffs else 'FAIL'} {cid} ({op}, {gk})")

        # the whole file as one batch
        if not args.no_batch:
            lines = [{"id": c.get("id"), "op": c.get("op"), "params": c.get("request", {})}
                     for c in cases]
            try:
                gb = g.batch(lines)
                results = gb.get("results", [])
                if len(results) != len(lines):
                    failures.append(f"Batch: {len(results)} results for {len(lines)} items")
                elif [r.get("id") for r in results] != [l["id"] for l in lines]:
                    failures.append("Batch: results out of input order")
                if h is not None:
                    status, hb, text = h.post("/v1/batch", {"requests": lines})
                    if not isinstance(hb, dict):
                        failures.append(f"POST /v1/batch: HTTP {status}: {text[:200]}")
                    else:
                        diffs = []
                        compare(gb, hb, "", args.rtol, diffs)
                        if diffs:
                            failures.append("Batch vs /v1/batch:\n    " + "\n    ".join(diffs[:20]))
            except (ParseError, g.grpc.RpcError) as e:
                failures.append(f"Batch: {e!r}")

        # Plot: the bytes of POST /v1/plot/{kind}, errors with the same code and pointer
        if h is not None:
            for kind, body in PLOT_CASES:
                gk, gv = g.plot(kind, body)
                status, doc, text = h.post(f"/v1/plot/{kind}", body)
                if gk == "ok" and status == 200:
                    if gv != text:
                        failures.append(f"Plot {kind}: the SVG differs from POST /v1/plot/{kind}")
                    else:
                        agreed += 1
                elif gk == "error" and isinstance(doc, dict) and "code" in doc:
                    hv = {"code": ERROR_CODES.get(doc.get("code"), str(doc.get("code")).upper()),
                          "message": doc.get("detail"), "field": doc.get("field")}
                    diffs = []
                    compare_errors(gv, hv, diffs, g.rpc_status is not None)
                    if diffs:
                        failures.append(f"Plot {kind} error:\n    " + "\n    ".join(diffs))
                    else:
                        agreed += 1
                else:
                    failures.append(f"Plot {kind}: gRPC {gk} ({gv if gk == 'error' else 'svg'}), "
                                    f"HTTP {status}: {text[:160]}")

    for f in failures:
        print("MISMATCH " + f)
    halves = "gRPC and HTTP" if h is not None else "gRPC only"
    print(f"{agreed} passed, {len(failures)} failed" + (f", {skipped} skipped" if skipped else ""))
    print(f"({len(cases)} cases from {args.cases}; {halves}; rtol {args.rtol:g})")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
