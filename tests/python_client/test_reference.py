"""trajpred_client's answers equal the PyTorch reference model (tests/reference/trajpred_ref.py)
on the same random weights, after the wire's metres -> ego-centred feet -> metres conversion, for
scenes in a road frame far from the origin; skipped without python3-torch."""
import os
import sys

import numpy as np
import pytest

import trajpred_client as tc
from server_fixtures import SOURCE_DIR

torch = pytest.importorskip("torch")
sys.path.insert(0, os.path.join(SOURCE_DIR, "tests", "reference"))
import trajpred_ref  # noqa: E402

FT = 0.3048


def test_answers_equal_the_pytorch_reference(start_server, tmp_path):
    torch.manual_seed(3)
    model = trajpred_ref.TrajPred("cnn_lstm")
    model.eval()
    weights = tmp_path / "py.safetensors"
    trajpred_ref.save_safetensors(str(weights), model.state_dict(),
                                  {"architecture": "cnn_lstm", "units": "ft"})
    s = start_server(f"--model=py={weights}")

    feet = trajpred_ref.plausible_scenes(40, torch.Generator().manual_seed(4)).double()
    metres = feet * FT + torch.tensor([1000.0, 25000.0], dtype=torch.float64)
    ego_now = metres[:, 4, 15, :]
    centred = ((metres - ego_now[:, None, None, :]) / FT).float()
    with torch.no_grad():
        want = (model(centred).double() * FT + ego_now[:, None, :]).numpy()
    scenes = metres.numpy()

    with tc.Client(s.target) as client:
        for i in range(5):
            got, ref = client.predict(scenes[i], return_model=True)
            assert ref.name == "py" and len(ref.version) == 64
            np.testing.assert_allclose(got, want[i], rtol=0, atol=2e-3)
        batch = client.batch_predict(scenes)
        assert not batch.errors
        np.testing.assert_allclose(batch.trajectories, want, rtol=0, atol=2e-3)
