"""trajpred_client against the real server: answers equal the C++ client's, every documented
error code surfaces as its exception, retries and deadlines."""
import json
import os
import subprocess
import threading
import time

import numpy as np
import pytest

import trajpred_client as tc
from example_traffic import example_scene
from server_fixtures import MODELS, SOURCE_DIR


def generated_scene(client_binary, seed):
    out = subprocess.run([client_binary, "example-scene", f"--seed={seed}"], check=True,
                         capture_output=True, text=True, timeout=30).stdout
    return np.array(json.loads(out)["tracks"], dtype=np.float64)


def cpp_predict(client_binary, server, scene_file):
    out = subprocess.run([client_binary, "predict", f"--scene={scene_file}", "--json",
                          f"--target={server.target}"], check=True, capture_output=True,
                         text=True, timeout=30).stdout
    return json.loads(out)


def test_predict_equals_cpp_client(server, client_binary, tmp_path):
    scenes = [example_scene()] + [generated_scene(client_binary, s) for s in (2, 3)]
    with tc.Client(server.target) as client:
        for i, scene in enumerate(scenes):
            path = tmp_path / f"scene{i}.json"
            path.write_text(json.dumps({"tracks": scene.tolist()}))
            want = cpp_predict(client_binary, server, path)
            got, model = client.predict(scene, return_model=True)
            assert got.shape == tc.FUTURE_SHAPE
            np.testing.assert_allclose(got, np.array(want["trajectory"]), rtol=0, atol=1e-9)
            assert (model.name, model.version) == (want["model"], want["version"])
            assert model.architecture == "cnn_lstm"


def test_batch_equals_predict_and_names_the_bad_scene(server, client_binary):
    scenes = np.stack([generated_scene(client_binary, s) for s in range(1, 6)])
    scenes[3, 2, 7, 1] = np.nan
    with tc.Client(server.target) as client:
        result = client.batch_predict(scenes)
        assert result.trajectories.shape == (5, 10, 2)
        assert list(result.errors) == [3]
        e = result.errors[3]
        assert isinstance(e, tc.InvalidArgument) and isinstance(e, ValueError)
        assert (e.scene, e.slot, e.point) == (3, 3, 7), e
        assert "scenes[3] slot 3 (left-lane preceding) point 7: y is NaN" in e.details
        assert np.isnan(result.trajectories[3]).all()
        # A batch sums in another order than a single scene: float32 rounding, not more.
        for i in (0, 1, 2, 4):
            np.testing.assert_allclose(result.trajectories[i], client.predict(scenes[i]),
                                       rtol=0, atol=1e-4)
        assert result.model.name == "cnn_lstm" and len(result.model.version) == 64
        with pytest.raises(tc.InvalidArgument):
            result.raise_for_errors()
        vanilla = client.batch_predict(scenes[:2], model="vanilla_lstm")
        assert not vanilla.errors and vanilla.model.architecture == "vanilla_lstm"


def test_packed_wire_gives_the_typed_answers_to_the_bit(server, client_binary):
    scenes = np.stack([generated_scene(client_binary, s) for s in range(1, 6)])
    scenes += np.array([512345.0, 5.4e6])  # UTM-sized coordinates
    scenes[3, 2, 7, 1] = np.nan
    with tc.Client(server.target) as typed, tc.Client(server.target, wire="packed") as packed:
        want, got = typed.batch_predict(scenes), packed.batch_predict(scenes)
        np.testing.assert_array_equal(got.trajectories, want.trajectories)
        assert list(got.errors) == [3]
        e = got.errors[3]
        assert isinstance(e, tc.InvalidArgument)
        assert (e.scene, e.slot, e.point) == (3, 3, 7), e
        assert e.details == want.errors[3].details
        assert got.model == want.model
        np.testing.assert_array_equal(packed.predict(scenes[0]), typed.predict(scenes[0]))
        with pytest.raises(tc.InvalidArgument) as bad:
            packed.predict(scenes[3])
        assert (bad.value.slot, bad.value.point) == (3, 7)
        assert "scene slot 3 (left-lane preceding) point 7: y is NaN" in bad.value.details
    with pytest.raises(ValueError, match="wire: must be one of typed, packed"):
        tc.Client(server.target, wire="json")


def test_models_and_health(server):
    with tc.Client(server.target) as client:
        models = client.list_models()
        assert [m.name for m in models] == ["cnn_lstm", "vanilla_lstm"]
        assert [m.is_default for m in models] == [True, False]
        info = client.model_info()
        assert info.name == "cnn_lstm" and info.loaded and info.reloads >= 1
        assert info.version == client.predict(example_scene(), return_model=True)[1].version
        assert client.model_info("vanilla_lstm").architecture == "vanilla_lstm"
        assert client.health() == "SERVING"
        assert client.health("trajpred.v1.TrajectoryPredictor") == "SERVING"


def test_invalid_argument_names_slot_and_point(server):
    scene = example_scene()
    scene[8, 3, 0] = np.nan
    with tc.Client(server.target) as client:
        with pytest.raises(tc.InvalidArgument) as e:
            client.predict(scene)
        assert (e.value.scene, e.value.slot, e.value.point) == (None, 9, 3)
        assert "slot 9 (right-lane preceding) point 3: x is NaN" in str(e.value)
        far = example_scene()
        far[0, 5, 1] += 5000.0  # 5 km from the ego: mixed frames or units
        with pytest.raises(tc.InvalidArgument) as e:
            client.predict(far)
        assert e.value.slot == 1 and e.value.point == 5
        with pytest.raises(ValueError, match=r"expected shape \(9, 16, 2\).*\(8, 16, 2\)"):
            client.predict(scene[:8])
        with pytest.raises(ValueError, match=r"scenes: expected shape \(n, 9, 16, 2\)"):
            client.batch_predict(scene)


def test_not_found(server):
    with tc.Client(server.target) as client:
        for call in (lambda: client.predict(example_scene(), model="nope"),
                     lambda: client.batch_predict(example_scene()[None], model="nope"),
                     lambda: client.model_info("nope")):
            with pytest.raises(tc.NotFound, match="nope"):
                call()


def test_deadline_exceeded(server):
    scenes = np.repeat(example_scene()[None], 2000, axis=0)
    with tc.Client(server.target, timeout=1e-4, retries=0) as client:
        with pytest.raises(tc.DeadlineExceeded):
            client.batch_predict(scenes)


def test_unavailable_without_weights_and_retries_bounded(start_server, tmp_path):
    s = start_server(f"--model=m={tmp_path}/missing.safetensors")
    with tc.Client(s.target, retries=0) as client:
        assert client.health() == "NOT_SERVING"
        assert not client.model_info().loaded
        with pytest.raises(tc.Unavailable):
            client.predict(example_scene())
    # Two retries wait at least 0.5 x (0.2 + 0.4) s; without retries the error is at once.
    with tc.Client(s.target, retries=2, backoff=0.2) as client:
        t0 = time.monotonic()
        with pytest.raises(tc.Unavailable):
            client.predict(example_scene())
        assert time.monotonic() - t0 >= 0.3
    # The deadline bounds the retries too.
    with tc.Client(s.target, retries=100, backoff=0.2, timeout=1.0) as client:
        t0 = time.monotonic()
        with pytest.raises((tc.Unavailable, tc.DeadlineExceeded)):
            client.predict(example_scene())
        assert time.monotonic() - t0 < 3.0


def test_resource_exhausted(start_server):
    s = start_server(f"--model=cnn_lstm={MODELS}/cnn_lstm_us101.safetensors",
                     "--max_message_bytes=8192", "--stream_max_streams=1",
                     "--stream_max_vehicles=30")  # whose packed answers fit in 8 KiB
    with tc.Client(s.target, retries=0) as client:
        with pytest.raises(tc.ResourceExhausted):
            client.batch_predict(np.repeat(example_scene()[None], 8, axis=0))
        # One stream held open after its first result: a second one is refused.
        release = threading.Event()

        def held():
            yield (1, 0, [(1, 1, 0.0, 0.0)])
            release.wait(30)

        first = client.stream(held())
        assert next(first).frame_id == 1
        with pytest.raises(tc.ResourceExhausted, match="stream_max_streams"):
            next(client.stream([(1, 0, [(1, 1, 0.0, 0.0)])]))
        release.set()
        first.close()


def test_invalid_batch_size(start_server):
    s = start_server(f"--model=cnn_lstm={MODELS}/cnn_lstm_us101.safetensors",
                     "--max_batch_scenes=4")
    with tc.Client(s.target) as client:
        with pytest.raises(tc.InvalidArgument, match="max_batch_scenes"):
            client.batch_predict(np.repeat(example_scene()[None], 5, axis=0))


def test_unauthenticated(start_server, tmp_path):
    token_file = tmp_path / "token"
    token_file.write_text("s3cret-token\n")
    s = start_server(f"--model=cnn_lstm={MODELS}/cnn_lstm_us101.safetensors",
                     f"--auth_token_file={token_file}")
    frames = [(1, 0, [(1, 1, 0.0, 0.0)])]
    for token in (None, "wrong"):
        with tc.Client(s.target, token=token) as client:
            with pytest.raises(tc.Unauthenticated):
                client.predict(example_scene())
            with pytest.raises(tc.Unauthenticated):
                client.list_models()
            with pytest.raises(tc.Unauthenticated):
                list(client.stream(frames))
            assert client.health() == "SERVING"  # probes stay open
    with tc.Client(s.target, token="s3cret-token") as client:
        assert client.predict(example_scene()).shape == (10, 2)
        assert len(list(client.stream(frames))) == 1


def test_bad_client_arguments():
    with pytest.raises(ValueError, match="timeout"):
        tc.Client("127.0.0.1:1", timeout=0)
    with pytest.raises(ValueError, match="tls.ca: cannot read /nonexistent.pem"):
        tc.Client("127.0.0.1:1", tls=tc.TlsConfig(ca="/nonexistent.pem"))


def test_api_doc_example_runs(server, capsys, monkeypatch):
    with open(os.path.join(SOURCE_DIR, "docs", "API.md")) as f:
        doc = f.read()
    start = doc.index("```python\n", doc.index("### The Python client")) + len("```python\n")
    example = doc[start:doc.index("```", start)]
    assert "127.0.0.1:50051" in example
    monkeypatch.chdir(SOURCE_DIR)
    exec(compile(example.replace("127.0.0.1:50051", server.target), "docs/API.md", "exec"), {})
    out = capsys.readouterr().out
    assert "NOT_FOUND: no model named 'nope'" in out, out
    assert "\nframe 39 (" in out and " skipped before it): {1: array(" in out, out
