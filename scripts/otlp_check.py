#!/usr/bin/env python3
"""End-to-end check of the OTLP trace export: a fake OTLP/gRPC collector on a loopback
port, the release server pointed at it with OTEL_EXPORTER_OTLP_ENDPOINT, one request, and
the exported `http` span with its route must arrive within a few seconds.

Usage: otlp_check.py --bin target/release/pulso"""
import argparse, json, os, signal, socket, subprocess, sys, threading, time, urllib.request
from concurrent import futures

import grpc
from opentelemetry.proto.collector.trace.v1 import trace_service_pb2, trace_service_pb2_grpc


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


class Collector(trace_service_pb2_grpc.TraceServiceServicer):
    def __init__(self):
        self.spans = []
        self.lock = threading.Lock()

    def Export(self, request, context):
        with self.lock:
            for rs in request.resource_spans:
                service = [a.value.string_value for a in rs.resource.attributes if a.key == "service.name"]
                for ss in rs.scope_spans:
                    for sp in ss.spans:
                        attrs = {a.key: (a.value.string_value or a.value.int_value) for a in sp.attributes}
                        self.spans.append((service, sp.name, attrs))
        return trace_service_pb2.ExportTraceServiceResponse()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    a = ap.parse_args()
    collector = Collector()
    server = grpc.server(futures.ThreadPoolExecutor(max_workers=4))
    trace_service_pb2_grpc.add_TraceServiceServicer_to_server(collector, server)
    cport = free_port()
    server.add_insecure_port(f"127.0.0.1:{cport}")
    server.start()
    http, grpc_port = free_port(), free_port()
    env = dict(os.environ, OTEL_EXPORTER_OTLP_ENDPOINT=f"http://127.0.0.1:{cport}",
               OTEL_BSP_SCHEDULE_DELAY="200", PULSO_JOB_STORE="memory", RUST_LOG="info")
    proc = subprocess.Popen([a.bin, "serve", "--http-addr", f"127.0.0.1:{http}", "--grpc-addr", f"127.0.0.1:{grpc_port}"],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        for _ in range(100):
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{http}/healthz", timeout=1)
                break
            except Exception:
                time.sleep(0.1)
        body = json.dumps({"system": {"num": [1], "den": [1, 1]}, "ts": 0.1}).encode()
        req = urllib.request.Request(f"http://127.0.0.1:{http}/v1/c2d", data=body,
                                     headers={"content-type": "application/json", "x-request-id": "otlp-check-1"})
        urllib.request.urlopen(req, timeout=5).read()
        deadline = time.time() + 15
        found = None
        while time.time() < deadline and not found:
            with collector.lock:
                found = next((s for s in collector.spans if s[1] == "http" and s[2].get("route") == "/v1/c2d"), None)
            time.sleep(0.1)
        if not found:
            print(f"FAIL: no exported http span for /v1/c2d (got {collector.spans[:5]})")
            sys.exit(1)
        service, name, attrs = found
        assert service == ["pulso"], service
        assert attrs.get("request_id") == "otlp-check-1", attrs
        assert attrs.get("op") == "c2d", attrs
        print(f"OTLP export ok: span '{name}' route={attrs.get('route')} op={attrs.get('op')} request_id={attrs.get('request_id')} status={attrs.get('status')}")
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=20)
        server.stop(0)


if __name__ == "__main__":
    main()
