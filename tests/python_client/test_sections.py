"""trajpred_client.SectionedClient: a dense synthetic corridor of 5,000 vehicles cut into 3
sections over 3 replicas on 127.0.0.1-3 answers every vehicle of every frame exactly as one
stream over the whole corridor does (futures to the bit, neighbours, slot masks, the incomplete
vehicles and their reasons); each replica carries one section's stream. The plan and the target
list on their own."""
import queue

import numpy as np
import pytest

import trajpred_client as tc
from server_fixtures import MODELS
from trajpred_client.sections import listed_targets

VEHICLES, LANES, FRAMES = 5000, 8, 35  # 3 s of history, then 5 frames predicted
RECEIVED = "trajpred_stream_frames_received_total"


def corridor():
    """VEHICLES on LANES lanes 3.5 m wide, 20 m apart in a lane, each lane at its own speed
    (22-27.6 m/s, so the side lanes' neighbours change from frame to frame), 10 Hz."""
    i = np.arange(VEHICLES)
    lane = 1 + i % LANES
    start = 20.0 * (i // LANES) + 2.5 * lane
    speed = 22.0 + 0.8 * lane
    for k in range(FRAMES):
        t = 0.1 * k
        rows = np.stack([i + 1, lane, 3.5 * (lane - 0.5) + 0.2 * np.sin(0.7 * t + i),
                         start + speed * t], axis=1)
        yield (k, k * 100_000, rows)


def lockstep(stream, frames):
    """Each frame sent once the previous one's result has arrived."""
    ready = queue.Queue()

    def requests():
        for frame in frames:
            yield frame
            ready.get(timeout=120)

    results = []
    for r in stream(requests()):
        results.append(r)
        ready.put(None)
    return results


def test_sections_answer_as_one_stream(start_server):
    replicas = [start_server(f"--address=127.0.0.{k + 1}:0", "--stream_max_vehicles=6000",
                             f"--model=m={MODELS}/cnn_lstm_empty_slots_us101.safetensors")
                for k in range(3)]
    frames = list(corridor())
    with tc.Client(replicas[0].target, wire="packed", timeout=None) as client:
        whole = lockstep(client.stream, frames)
    plan = tc.SectionPlan.for_frames(frames, sections=3, halo_m=tc.DEFAULT_HALO_M)
    target = "ipv4:" + ",".join(f"127.0.0.{k + 1}:{r.port}" for k, r in enumerate(replicas))
    before = [r.metrics()[RECEIVED] for r in replicas]
    with tc.SectionedClient(target, plan, seed=7, wire="packed", timeout=None) as client:
        assert sorted(client.targets) == sorted(listed_targets(target))
        cut = lockstep(client.stream, frames)
    # One section's stream on each replica: every frame went to each once.
    assert [r.metrics()[RECEIVED] - b for r, b in zip(replicas, before)] == [FRAMES] * 3

    assert [r.frame_id for r in cut] == [r.frame_id for r in whole] == list(range(FRAMES))
    compared = 0
    for a, b in zip(whole, cut):
        assert a.error is None and b.error is None
        assert a.skipped_frames == 0 and b.skipped_frames == 0
        assert b.incomplete == a.incomplete, a.frame_id
        assert b.predictions.keys() == a.predictions.keys(), a.frame_id
        for v, p in a.predictions.items():
            q = b.predictions[v]
            assert np.array_equal(q.future, p.future), (a.frame_id, v, q.future - p.future)
            assert (q.neighbour_ids, q.slot_mask, q.fallback, q.model) == (
                p.neighbour_ids, p.slot_mask, p.fallback, p.model), (a.frame_id, v)
        compared += len(a.predictions)
    # Every vehicle of the frames after the first 3 s, the side lanes' neighbours included.
    assert compared == VEHICLES * (FRAMES - 30)
    assert all(len(a.predictions) + len(a.incomplete) == VEHICLES for a in whole)


def test_plan_owners_and_spans():
    plan = tc.SectionPlan(3, 0.0, 300.0, halo_m=10.0)
    y = np.array([-5.0, 0.0, 99.9, 100.0, 250.0, 300.0, 400.0, np.nan])
    assert plan.owner(y).tolist() == [0, 0, 0, 1, 2, 2, 2, 0]
    assert plan.in_span(0, [-1e9, 109.0, 111.0]).tolist() == [True, True, False]
    assert plan.in_span(1, [89.0, 91.0, 209.0, 211.0]).tolist() == [False, True, True, False]
    assert plan.in_span(2, [189.0, 191.0, 1e9]).tolist() == [False, True, True]
    # Every position is in its owner's span.
    ys = np.linspace(-50, 350, 4001)
    owners = plan.owner(ys)
    assert all(plan.in_span(int(k), [v])[0] for k, v in zip(owners, ys))
    with pytest.raises(ValueError, match="sections"):
        tc.SectionPlan(0, 0.0, 1.0)
    with pytest.raises(ValueError, match="halo_m"):
        tc.SectionPlan(2, 0.0, 1.0, halo_m=-1)
    with pytest.raises(ValueError, match="no vehicle"):
        tc.SectionPlan.for_frames([(0, 0, [])], 2)


def test_list_targets_are_split_and_shuffled_per_client():
    assert listed_targets("ipv4:127.0.0.1:1,127.0.0.2:2") == ["ipv4:127.0.0.1:1",
                                                              "ipv4:127.0.0.2:2"]
    assert listed_targets("ipv6:[::1]:1,[::2]:2") == ["ipv6:[::1]:1", "ipv6:[::2]:2"]
    assert listed_targets("a:1,b:2") == ["a:1", "b:2"]
    assert listed_targets("dns:///trajpred:50051") == ["dns:///trajpred:50051"]
    assert listed_targets("127.0.0.1:50051") == ["127.0.0.1:50051"]
    target = "ipv4:" + ",".join(f"127.0.0.{k}:5005{k}" for k in range(1, 7))
    plan = tc.SectionPlan(2, 0.0, 1.0)
    # Separate clients (seeds) start their sections on different replicas.
    firsts = set()
    for seed in range(12):
        with tc.SectionedClient(target, plan, seed=seed) as c:
            assert len(set(c.targets)) == 2
            firsts.add(c.targets[0])
    assert len(firsts) >= 4
