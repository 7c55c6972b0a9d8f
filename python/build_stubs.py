#!/usr/bin/python3
"""Generates the package's gRPC stubs from the repository's proto/ with Debian's protoc and
grpc_python_plugin, into trajpred_client/_proto, so that nothing generated is committed.

protoc writes imports rooted at the proto path (`from trajpred.v1 import trajpred_pb2`, and
`grpc.health.v1`, which would shadow the grpc package), so they are rewritten to live under
trajpred_client._proto.

  build_stubs.py --out DIR   # DIR/trajpred_client: the package's sources plus its stubs
"""
import argparse
import os
import re
import shutil
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_PROTO_DIR = os.path.join(os.path.dirname(HERE), "proto")
PROTOS = ["trajpred/v1/trajpred.proto", "trajpred/v1/stream.proto", "grpc/health/v1/health.proto"]
PACKAGE = "trajpred_client._proto"


def find_tool(name, env):
    path = os.environ.get(env) or shutil.which(name)
    if not path:
        sys.exit(f"build_stubs: {name} not found (Debian: apt-get install protobuf-compiler "
                 f"protobuf-compiler-grpc), or set {env}")
    return path


def generate(out_dir, proto_dir=None):
    """Writes the stubs of PROTOS into out_dir (the _proto package directory)."""
    proto_dir = proto_dir or os.environ.get("TRAJPRED_PROTO_DIR") or DEFAULT_PROTO_DIR
    for p in PROTOS:
        if not os.path.isfile(os.path.join(proto_dir, p)):
            sys.exit(f"build_stubs: {p} not found under {proto_dir} (build from a trajpred "
                     "checkout, or set TRAJPRED_PROTO_DIR)")
    protoc = find_tool("protoc", "PROTOC")
    plugin = find_tool("grpc_python_plugin", "GRPC_PYTHON_PLUGIN")
    os.makedirs(out_dir, exist_ok=True)
    subprocess.run([protoc, f"-I{proto_dir}", f"--python_out={out_dir}",
                    f"--grpc_python_out={out_dir}", f"--plugin=protoc-gen-grpc_python={plugin}"] +
                   [os.path.join(proto_dir, p) for p in PROTOS], check=True)
    rooted = re.compile(r"^from (trajpred|grpc\.health)(\.v1) import", re.M)
    for root, _, files in os.walk(out_dir):
        with open(os.path.join(root, "__init__.py"), "a"):
            pass
        for f in files:
            if f.endswith(".py") and f != "__init__.py":
                path = os.path.join(root, f)
                with open(path) as fh:
                    text = fh.read()
                with open(path, "w") as fh:
                    fh.write(rooted.sub(rf"from {PACKAGE}.\1\2 import", text))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, help="directory that receives trajpred_client/")
    parser.add_argument("--proto_dir", default=None, help="the repository's proto/")
    args = parser.parse_args()
    package = os.path.join(args.out, "trajpred_client")
    if os.path.isdir(package):
        shutil.rmtree(package)
    shutil.copytree(os.path.join(HERE, "trajpred_client"), package,
                    ignore=shutil.ignore_patterns("__pycache__", "_proto"))
    generate(os.path.join(package, "_proto"), args.proto_dir)


if __name__ == "__main__":
    main()
