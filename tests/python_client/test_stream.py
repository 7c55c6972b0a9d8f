"""trajpred_client.stream against the real server: a lock-step replay of the shared NGSIM
chunk's first frames (predictions equal the C++ client's offline scene for the same vehicle and
frame), frame and config errors, and the stream metrics on the live server's /metrics."""
import csv
import json
import queue
import subprocess
import threading
import time
from collections import defaultdict

import numpy as np
import pytest

import trajpred_client as tc
from example_traffic import highway

FT = 0.3048
FIRST_FRAME, LAST_FRAME = 8, 180  # the road fills up from about frame 140


def ngsim_frames(path, first, last):
    """(frame_id, time_us, [(id, lane, x, y)] in metres) for NGSIM frames first..last."""
    by_frame = defaultdict(list)
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            frame = int(row["Frame_ID"])
            if first <= frame <= last:
                by_frame[frame].append((int(row["Vehicle_ID"]), int(row["Lane_ID"]),
                                        float(row["Local_X"]) * FT, float(row["Local_Y"]) * FT))
    return [(f, f * 100_000, sorted(by_frame[f])) for f in sorted(by_frame)]


def lockstep(client, frames, **kwargs):
    """Sends each frame once the previous one's result has arrived."""
    ready = queue.Queue()

    def requests():
        for frame in frames:
            yield frame
            ready.get(timeout=30)

    results = []
    for r in client.stream(requests(), **kwargs):
        results.append(r)
        ready.put(None)
    return results


def test_replay_of_the_shared_chunk(server, client_binary, ngsim_csv):
    frames = ngsim_frames(ngsim_csv, FIRST_FRAME, LAST_FRAME)
    assert len(frames) == LAST_FRAME - FIRST_FRAME + 1
    with tc.Client(server.target) as client:
        results = lockstep(client, frames, fallback_model="vanilla_lstm")
    assert [r.frame_id for r in results] == [f[0] for f in frames]
    assert all(r.error is None and r.skipped_frames == 0 for r in results)
    # 3 s of history (30 frames) before the first complete neighbourhood can be predicted.
    predicted = [(r.frame_id, v, p) for r in results for v, p in r.predictions.items()
                 if not p.fallback]
    assert predicted and min(f for f, _, _ in predicted) >= FIRST_FRAME + 30
    assert all(p.model.name == "cnn_lstm" and p.neighbour_ids[4] == v for _, v, p in predicted)
    assert any(p.fallback and p.model.name == "vanilla_lstm"
               for r in results for p in r.predictions.values())
    # The stream's scene of a vehicle is the offline pipeline's: the same future to 1e-3 m.
    for frame, vehicle, p in predicted[:: max(1, len(predicted) // 5)]:
        out = subprocess.run([client_binary, "predict", f"--ngsim={ngsim_csv}",
                              f"--vehicle={vehicle}", f"--frame={frame}", "--json",
                              f"--target={server.target}"], check=True, capture_output=True,
                             text=True, timeout=60).stdout
        np.testing.assert_allclose(p.future, np.array(json.loads(out)["trajectory"]), rtol=0,
                                   atol=1e-3, err_msg=f"vehicle {vehicle} frame {frame}")


def test_frame_errors_do_not_end_the_stream(server):
    frames = [(1, 100_000, [(1, 1, 0.0, 0.0)]),
              (2, 100_000, [(1, 1, 0.0, 1.0)]),  # time not after the previous frame's
              (3, 200_000, [(1, 1, 0.0, float("nan"))]),
              (4, 300_000, np.array([[1, 1, 0.0, 2.0]]))]
    with tc.Client(server.target) as client:
        results = {r.frame_id: r for r in lockstep(client, frames)}
    assert isinstance(results[2].error, tc.InvalidArgument)
    assert "frame 2" in results[2].error.details
    assert isinstance(results[3].error, tc.InvalidArgument)
    assert results[1].error is None and results[4].error is None
    assert results[4].incomplete and 1 in results[4].incomplete


def test_packed_frames_and_results_carry_the_typed_forms_values(server, ngsim_csv):
    frames = ngsim_frames(ngsim_csv, 100, LAST_FRAME)
    bad = (frames[-1][0] + 1, frames[-1][1] + 100_000, [(1, 1, 0.0, float("nan"))])
    with tc.Client(server.target) as typed, tc.Client(server.target, wire="packed") as packed:
        want = lockstep(typed, frames + [bad], fallback_model="constant_velocity")
        got = lockstep(packed, frames + [bad], fallback_model="constant_velocity")
    assert len(got) == len(want) and any(r.predictions for r in want)
    assert any(r.incomplete for r in want), "incomplete lists compared"
    for g, w in zip(got, want):
        assert (g.frame_id, sorted(g.predictions), g.incomplete) == \
            (w.frame_id, sorted(w.predictions), w.incomplete)
        for v, p in w.predictions.items():
            np.testing.assert_array_equal(g.predictions[v].future, p.future)
            assert (g.predictions[v].neighbour_ids, g.predictions[v].model,
                    g.predictions[v].fallback, g.predictions[v].slot_mask) == \
                (p.neighbour_ids, p.model, p.fallback, p.slot_mask)
            assert p.slot_mask == (0x010 if p.fallback else 0x1ff)
    kinds = {p.fallback for r in got for p in r.predictions.values()}
    assert kinds == {False, True}, "both model and fallback answers compared"
    assert isinstance(got[-1].error, tc.InvalidArgument)
    assert got[-1].error.details == want[-1].error.details


def test_malformed_packed_results_are_named():
    """The client's decoding of packed answers checks every length and index it relies on."""
    from trajpred_client import client as impl
    from trajpred_client._proto.trajpred.v1 import stream_pb2

    def decoded(**fields):
        return impl._frame_result(stream_pb2.FrameResult(frame_id=7, **fields))

    ids = np.array([3, 5], dtype="<i4").tobytes()
    neighbours = np.full((2, 9), -1, dtype="<i4").tobytes()
    good = stream_pb2.PackedIncomplete(count=2, vehicle_ids=ids, neighbour_ids=neighbours,
                                       reason_index=np.array([0, 0], dtype="<i4").tobytes(),
                                       reasons=["slot 5 (ego) is empty"])
    assert decoded(packed_incomplete=good).incomplete == {3: "slot 5 (ego) is empty",
                                                          5: "slot 5 (ego) is empty"}
    short = stream_pb2.PackedIncomplete()
    short.CopyFrom(good)
    short.neighbour_ids = neighbours[:-1]
    with pytest.raises(tc.TrajpredError, match="frame 7: packed_incomplete.neighbour_ids holds 71"):
        decoded(packed_incomplete=short)
    out_of_range = stream_pb2.PackedIncomplete()
    out_of_range.CopyFrom(good)
    out_of_range.reason_index = np.array([0, 1], dtype="<i4").tobytes()
    with pytest.raises(tc.TrajpredError, match="reason_index holds 0..1; reasons holds 1"):
        decoded(packed_incomplete=out_of_range)
    with pytest.raises(tc.TrajpredError, match="packed_predictions.futures holds 0 bytes"):
        decoded(packed_predictions=stream_pb2.PackedPredictions(
            count=1, vehicle_ids=ids[:4], neighbour_ids=neighbours[:36], fallback=b"\0"))


def test_bad_config_ends_the_stream(server):
    frames = [(1, 0, [(1, 1, 0.0, 0.0)])]
    with tc.Client(server.target) as client:
        with pytest.raises(tc.NotFound, match="config.model"):
            list(client.stream(frames, model="nope"))
        with pytest.raises(tc.InvalidArgument, match="config.fallback_model"):
            list(client.stream(frames, fallback_model="cnn_lstm"))


def wait_for(condition, timeout=10.0):
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


def test_stream_metrics(server):
    names = ["received", "predicted", "skipped", "refused"]

    def counts():
        m = server.metrics()
        c = {n: m[f"trajpred_stream_frames_{n}_total"] for n in names}
        c["latency"] = m["trajpred_stream_frame_latency_seconds_count"]
        c["vehicles"] = m["trajpred_stream_frame_vehicles_sum"]
        c["open"] = m["trajpred_stream_open_streams"]
        return c

    assert wait_for(lambda: counts()["open"] == 0)
    before = counts()
    frames = list(highway(40))
    frames.insert(20, (999, frames[19][1], frames[19][2]))  # refused: time not increasing
    opened = threading.Event()
    go = threading.Event()

    def requests():
        yield frames[0]
        opened.set()
        go.wait(30)
        yield from frames[1:]  # as fast as gRPC sends: some are skipped

    with tc.Client(server.target) as client:
        results = []
        consumer = threading.Thread(target=lambda: results.extend(client.stream(requests())))
        consumer.start()
        assert opened.wait(30)
        assert wait_for(lambda: counts()["open"] == before["open"] + 1)
        go.set()
        consumer.join(60)
        assert not consumer.is_alive()
    assert wait_for(lambda: counts()["open"] == before["open"])
    after = counts()
    d = {k: after[k] - before[k] for k in after}
    assert d["received"] == len(frames)
    assert d["predicted"] + d["skipped"] + d["refused"] == len(frames)
    assert d["refused"] == 1
    assert d["predicted"] == sum(1 for r in results if r.error is None)
    assert d["skipped"] == sum(r.skipped_frames for r in results)
    assert d["latency"] == d["predicted"]
    assert d["vehicles"] == 12 * d["predicted"]


def test_a_malformed_frame_raises_in_the_caller(server):
    frames = [(1, 0, [(1, 1, 0.0, 0.0)]), (2, 100_000, [(1, 1, 0.0)])]
    with tc.Client(server.target) as client:
        with pytest.raises(ValueError, match=r"frames\[1\]: expected \(frame_id, time_us"):
            list(client.stream(frames))
