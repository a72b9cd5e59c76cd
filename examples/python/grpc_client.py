#!/usr/bin/env python3
"""Calls pulso's gRPC door (pulso.v1.AnalysisService/C2d) on the seed example and prints
the answer.

The example: the pulse transfer function (ideal sampler, no hold) of
G(s) = 6/((s+1)(s+4)) at T = 0.5 s, whose answer is
G(z) = 0.94239 z / ((z - 0.60653)(z - 0.13533)).

Needs `pip install grpcio grpcio-tools`; the Python stubs are generated from proto/ into a
temporary directory at run time (no generated code is kept in the repository).

    cargo run --example grpc_server -- 127.0.0.1:50051    # or: pulso serve
    python examples/python/grpc_client.py --addr 127.0.0.1:50051
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PROTO_DIR = os.path.join(REPO, "proto")


def generate_stubs(out_dir):
    """Compiles every .proto under proto/ into out_dir and puts it on sys.path."""
    protos = []
    for root, _dirs, files in os.walk(PROTO_DIR):
        protos += [os.path.join(root, f) for f in files if f.endswith(".proto")]
    cmd = [sys.executable, "-m", "grpc_tools.protoc", "-I" + PROTO_DIR,
           "--python_out=" + out_dir, "--grpc_python_out=" + out_dir] + sorted(protos)
    subprocess.run(cmd, check=True)
    sys.path.insert(0, out_dir)


def to_dict(message):
    """The message as protobuf's canonical JSON mapping, with every field that has no
    presence printed even when it holds its default: a zero at the origin is
    {"re": 0.0, "im": 0.0}, not {}, and `delay: 0` is shown. (Fields with presence, the
    `optional double`s, are still left out when unset: absent means null.)"""
    from google.protobuf import json_format
    try:  # protobuf >= 5.26
        return json_format.MessageToDict(message, preserving_proto_field_name=True,
                                         always_print_fields_with_no_presence=True)
    except TypeError:  # older protobuf names the same option differently
        return json_format.MessageToDict(message, preserving_proto_field_name=True,
                                         including_default_value_fields=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--addr", default=os.environ.get("PULSO_GRPC_ADDR", "127.0.0.1:50051"),
                    help="host:port of the gRPC listener (default 127.0.0.1:50051)")
    ap.add_argument("--ts", type=float, default=0.5, help="sample time in seconds (default 0.5)")
    ap.add_argument("--timeout", type=float, default=10.0, help="deadline of the call in seconds")
    args = ap.parse_args()

    try:
        import grpc
        from google.protobuf import json_format
    except ImportError:
        sys.exit("needs: pip install grpcio grpcio-tools")

    with tempfile.TemporaryDirectory(prefix="pulso-stubs-") as tmp:
        generate_stubs(tmp)
        from pulso.v1 import analysis_pb2, analysis_pb2_grpc, system_pb2

        # the same document as the HTTP body of POST /v1/c2d
        body = {"system": {"num": [6.0], "den": [1.0, 5.0, 4.0]}, "ts": args.ts, "method": "pulse"}
        request = json_format.ParseDict(body, analysis_pb2.C2dRequest())
        # or, field by field:
        assert request == analysis_pb2.C2dRequest(
            system=system_pb2.System(num=[6.0], den=[1.0, 5.0, 4.0]), ts=args.ts, method="pulse")

        with grpc.insecure_channel(args.addr) as channel:
            stub = analysis_pb2_grpc.AnalysisServiceStub(channel)
            try:
                response, call = stub.C2d.with_call(
                    request, timeout=args.timeout,
                    metadata=[("x-request-id", "grpc-client-example")])
            except grpc.RpcError as e:
                print(f"C2d failed: {e.code().name}: {e.details()}", file=sys.stderr)
                return 1
        answer = to_dict(response)
        request_id = dict(call.initial_metadata()).get("x-request-id")
        print(f"request id: {request_id}")
        print(f"G(z) = {response.system.display}")
        print(json.dumps(answer, indent=2, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
