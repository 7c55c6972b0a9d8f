#!/usr/bin/python3
"""A client in another language: Python's own gRPC (python3-grpcio) with stubs generated from
proto/ by protoc, against the real trajpred-server. Its answers must equal the PyTorch
reference model (tests/reference/trajpred_ref.py) on the same weights, after the wire's
metres -> ego-centred feet -> metres conversion; a bad scene in a batch gets an error naming it.

  python_client_test.py PATH/TO/trajpred-server
Exit 77 (skipped) when grpcio or torch is missing.
"""
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tests", "reference"))
try:
    import grpc
    import numpy as np
    import torch
    import trajpred_ref
except ImportError as e:  # pragma: no cover
    print(f"SKIP: {e}")
    sys.exit(77)

FT = 0.3048


def stubs(out):
    subprocess.run(["protoc", "-I", os.path.join(ROOT, "proto"), "--python_out", out,
                    "--grpc_python_out", out,
                    "--plugin=protoc-gen-grpc_python=/usr/bin/grpc_python_plugin",
                    os.path.join(ROOT, "proto", "trajpred", "v1", "trajpred.proto")], check=True)
    sys.path.insert(0, out)
    from trajpred.v1 import trajpred_pb2, trajpred_pb2_grpc
    return trajpred_pb2, trajpred_pb2_grpc


def main():
    server_binary = sys.argv[1]
    work = tempfile.mkdtemp(prefix="trajpred_pytest_")
    pb, pb_grpc = stubs(work)
    torch.manual_seed(3)
    model = trajpred_ref.TrajPred("cnn_lstm")
    model.eval()
    weights = os.path.join(work, "m.safetensors")
    trajpred_ref.save_safetensors(weights, model.state_dict(), {"architecture": "cnn_lstm", "units": "ft"})
    ports = os.path.join(work, "ports")
    log = open(os.path.join(work, "log"), "w")
    server = subprocess.Popen([server_binary, "--model", f"py={weights}", "--address", "127.0.0.1:0",
                               "--metrics_address", "", "--port_file", ports], stderr=log, stdout=log)
    try:
        for _ in range(400):
            if os.path.exists(ports):
                break
            assert server.poll() is None, open(os.path.join(work, "log")).read()
            time.sleep(0.05)
        port = int(open(ports).read().split()[0])
        channel = grpc.insecure_channel(f"127.0.0.1:{port}")
        stub = pb_grpc.TrajectoryPredictorStub(channel)

        # Scenes in ego-centred feet, moved to a road frame far from the origin, in metres.
        feet = trajpred_ref.plausible_scenes(40, torch.Generator().manual_seed(4)).double()
        offset = torch.tensor([1000.0, 25000.0], dtype=torch.float64)
        metres = feet * FT + offset

        def to_pb(scene):
            return pb.Scene(tracks=[pb.Track(points=[pb.Point(x=float(p[0]), y=float(p[1])) for p in t])
                                    for t in scene])

        ego_now = metres[:, 4, 15, :]
        centred = ((metres - ego_now[:, None, None, :]) / FT).float()
        with torch.no_grad():
            want = model(centred).double() * FT + ego_now[:, None, :]

        for i in range(5):
            r = stub.Predict(pb.PredictRequest(scene=to_pb(metres[i])), timeout=10)
            got = np.array([[p.x, p.y] for p in r.trajectory.points])
            assert r.model.name == "py" and len(r.model.version) == 64, r.model
            assert np.allclose(got, want[i].numpy(), atol=2e-3), (i, got, want[i])

        scenes = [to_pb(s) for s in metres]
        scenes[7].tracks[2].points[3].x = float("nan")
        r = stub.BatchPredict(pb.BatchPredictRequest(scenes=scenes), timeout=10)
        assert len(r.results) == 40
        for i, res in enumerate(r.results):
            if i == 7:
                assert res.WhichOneof("result") == "error", res
                assert "scenes[7] slot 3 (left-lane preceding) point 3: x is NaN" in res.error.message
                continue
            got = np.array([[p.x, p.y] for p in res.trajectory.points])
            assert np.allclose(got, want[i].numpy(), atol=2e-3), (i, got, want[i])

        try:
            stub.Predict(pb.PredictRequest(model="nope", scene=scenes[0]), timeout=10)
            raise AssertionError("unknown model answered")
        except grpc.RpcError as e:
            assert e.code() == grpc.StatusCode.NOT_FOUND, e
        bad = pb.Scene(tracks=list(scenes[0].tracks)[:8])
        try:
            stub.Predict(pb.PredictRequest(scene=bad), timeout=10)
            raise AssertionError("8 tracks answered")
        except grpc.RpcError as e:
            assert e.code() == grpc.StatusCode.INVALID_ARGUMENT and "8 tracks" in e.details(), e
        print("python client: OK")
    finally:
        server.terminate()
        assert server.wait(timeout=20) == 0, "the server did not drain cleanly"


if __name__ == "__main__":
    main()
