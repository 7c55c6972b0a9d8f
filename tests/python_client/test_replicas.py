"""trajpred_client against three replicas on 127.0.0.1-3 behind one ipv4: target: round_robin
spreads the calls evenly, and a replica killed between calls costs no failed call."""
import pytest

import trajpred_client as tc
from example_traffic import example_scene
from server_fixtures import MODELS

CALLS = "trajpred_requests_total{code=\"OK\",method=\"Predict\"}"


def test_auto_lb_policy_and_bad_value():
    assert tc.client.auto_lb_policy("dns:///trajpred-headless:50051") == "round_robin"
    assert tc.client.auto_lb_policy("ipv4:127.0.0.1:1,127.0.0.2:1") == "round_robin"
    assert tc.client.auto_lb_policy("ipv4:127.0.0.1:1") == "pick_first"
    assert tc.client.auto_lb_policy("127.0.0.1:50051") == "pick_first"
    with pytest.raises(ValueError, match="lb_policy: must be one of"):
        tc.Client("127.0.0.1:1", lb_policy="random")


def test_round_robin_spreads_and_survives_a_killed_replica(start_server):
    replicas = [start_server(f"--address=127.0.0.{i + 1}:0",
                             f"--model=m={MODELS}/cnn_lstm_us101.safetensors")
                for i in range(3)]
    target = "ipv4:" + ",".join(f"127.0.0.{i + 1}:{r.port}" for i, r in enumerate(replicas))
    scene = example_scene()
    try:
        with tc.Client(target) as client:
            assert client.lb_policy == "round_robin"
            # Until every replica is connected the ready ones take the calls: counted from then.
            for _ in range(30):
                client.predict(scene)
            before = [r.metrics()[CALLS] for r in replicas]
            for _ in range(300):
                client.predict(scene)
            calls = [r.metrics()[CALLS] - b for r, b in zip(replicas, before)]
            assert sum(calls) == 300
            for n in calls:
                assert 0.8 * 100 <= n <= 1.2 * 100, calls
            replicas[1].kill()
            total = replicas[0].metrics()[CALLS] + replicas[2].metrics()[CALLS]
            for _ in range(100):
                client.predict(scene)
            assert replicas[0].metrics()[CALLS] + replicas[2].metrics()[CALLS] == total + 100
    finally:
        replicas[1].kill()
