#!/usr/bin/python3
"""The baseline a researcher would deploy: a Python gRPC server (python3-grpcio) serving
trajpred.v1.TrajectoryPredictor's Predict and BatchPredict with the PyTorch reference model
(tests/reference/trajpred_ref.py), doing the same metres -> ego-centred feet -> metres conversion
as trajpred-server. Used by bench/server_bench.py for the comparison in docs/BENCHMARKS.md.

  /usr/bin/python3 bench/python_server.py --weights FILE --address 127.0.0.1:50061 [--workers 8]
"""
import argparse
import concurrent.futures
import hashlib
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tests", "reference"))

import grpc  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
import trajpred_ref  # noqa: E402

FEET_PER_METRE = 1.0 / 0.3048


def load_stubs():
    """Generates the Python messages and stubs from proto/ with protoc and Debian's plugin."""
    out = tempfile.mkdtemp(prefix="trajpred_py_")
    subprocess.run(["protoc", "-I", os.path.join(ROOT, "proto"), "--python_out", out,
                    "--grpc_python_out", out,
                    "--plugin=protoc-gen-grpc_python=/usr/bin/grpc_python_plugin",
                    os.path.join(ROOT, "proto", "trajpred", "v1", "trajpred.proto")], check=True)
    sys.path.insert(0, out)
    from trajpred.v1 import trajpred_pb2, trajpred_pb2_grpc
    return trajpred_pb2, trajpred_pb2_grpc


pb, pb_grpc = load_stubs()


def scene_array(scene):
    """(9, 16, 2) metres in the caller's frame, or None when the counts are wrong."""
    if len(scene.tracks) != 9 or any(len(t.points) != 16 for t in scene.tracks):
        return None
    return np.array([[[p.x, p.y] for p in t.points] for t in scene.tracks], dtype=np.float64)


class Servicer(pb_grpc.TrajectoryPredictorServicer):
    def __init__(self, model, ref):
        self.model = model
        self.ref = ref

    def _predict(self, arrays):
        origins = np.stack([a[4, 15] for a in arrays])  # the ego now
        feet = np.stack([(a - o) * FEET_PER_METRE for a, o in zip(arrays, origins)])
        with torch.no_grad():
            future = self.model(torch.from_numpy(feet.astype(np.float32))).numpy()
        return future.astype(np.float64) / FEET_PER_METRE + origins[:, None, :]

    def _trajectory(self, points):
        return pb.Trajectory(points=[pb.Point(x=float(x), y=float(y)) for x, y in points])

    def Predict(self, request, context):
        a = scene_array(request.scene)
        if a is None or not np.isfinite(a).all():
            context.abort(grpc.StatusCode.INVALID_ARGUMENT, "scene: need 9 tracks of 16 finite points")
        return pb.PredictResponse(trajectory=self._trajectory(self._predict([a])[0]), model=self.ref)

    def BatchPredict(self, request, context):
        arrays = [scene_array(s) for s in request.scenes]
        good = [i for i, a in enumerate(arrays) if a is not None and np.isfinite(a).all()]
        results = [pb.SceneResult(error=pb.SceneError(code=3, message=f"scenes[{i}]: bad scene"))
                   for i in range(len(arrays))]
        if good:
            futures = self._predict([arrays[i] for i in good])
            for k, i in enumerate(good):
                results[i] = pb.SceneResult(trajectory=self._trajectory(futures[k]))
        return pb.BatchPredictResponse(results=results, model=self.ref)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", required=True)
    parser.add_argument("--address", default="127.0.0.1:50061")
    parser.add_argument("--workers", type=int, default=8, help="gRPC thread pool size")
    parser.add_argument("--port_file", help="write the bound port here once serving")
    args = parser.parse_args()
    tensors, metadata = trajpred_ref.load_safetensors(args.weights)
    model = trajpred_ref.TrajPred(metadata["architecture"])
    model.load_state_dict(tensors)
    model.eval()
    with open(args.weights, "rb") as f:
        version = hashlib.sha256(f.read()).hexdigest()
    ref = pb.ModelRef(name="python", version=version, architecture=metadata["architecture"])
    server = grpc.server(concurrent.futures.ThreadPoolExecutor(max_workers=args.workers),
                         options=[("grpc.max_receive_message_length", 64 << 20),
                                  ("grpc.max_send_message_length", 64 << 20)])
    pb_grpc.add_TrajectoryPredictorServicer_to_server(Servicer(model, ref), server)
    port = server.add_insecure_port(args.address)
    server.start()
    if args.port_file:
        with open(args.port_file + ".tmp", "w") as f:
            f.write(f"{port}\n")
        os.rename(args.port_file + ".tmp", args.port_file)
    print(f"python_server: serving {metadata['architecture']} on port {port}", file=sys.stderr)
    server.wait_for_termination()


if __name__ == "__main__":
    main()
