"""trajpred_client against an in-process fake server whose every reply is wrong in one count or
shape: the client raises a TrajpredError naming what is wrong instead of returning it as an
answer, on every path (Predict, BatchPredict, SceneStream; typed and packed). Also the frames the
client sends: a vehicle array that is not [k, 4] is refused before it is sent, whichever wire.
And the range flags: answers marked outside the trained range are exposed (and warned about) on
every path, typed and packed."""
import concurrent.futures

import grpc
import numpy as np
import pytest

import trajpred_client as tc
from trajpred_client._proto.trajpred.v1 import (stream_pb2, stream_pb2_grpc, trajpred_pb2,
                                                trajpred_pb2_grpc)

SCENE = np.zeros(tc.SCENE_SHAPE)


class Fake(trajpred_pb2_grpc.TrajectoryPredictorServicer, stream_pb2_grpc.SceneStreamServicer):
    """Answers every unary call with `reply` and every stream, after its first frame, with
    `results`, whatever was asked."""

    reply = None
    results = ()

    def Predict(self, request, context):
        return self.reply

    def BatchPredict(self, request, context):
        return self.reply

    def StreamScene(self, requests, context):
        next(requests)  # the config
        next(requests)  # the first frame
        yield from self.results


@pytest.fixture(scope="module")
def fake():
    servicer = Fake()
    server = grpc.server(concurrent.futures.ThreadPoolExecutor(max_workers=4))
    trajpred_pb2_grpc.add_TrajectoryPredictorServicer_to_server(servicer, server)
    stream_pb2_grpc.add_SceneStreamServicer_to_server(servicer, server)
    port = server.add_insecure_port("127.0.0.1:0")
    server.start()
    servicer.target = f"127.0.0.1:{port}"
    yield servicer
    server.stop(None)


def trajectory(points):
    return trajpred_pb2.Trajectory(points=[trajpred_pb2.Point(x=0.0, y=float(k))
                                           for k in range(points)])


def packed_futures(count, points):
    """`count` futures in the bytes of `points` points."""
    return trajpred_pb2.PackedTrajectories(count=count, xy=np.zeros((points, 2)).tobytes())


def test_typed_predict_checks_the_future(fake):
    fake.reply = trajpred_pb2.PredictResponse(trajectory=trajectory(3))
    with tc.Client(fake.target, retries=0) as client:
        with pytest.raises(tc.TrajpredError, match="trajectory holds 3 points, a future has 10"):
            client.predict(SCENE)
        fake.reply = trajpred_pb2.PredictResponse(trajectory=trajectory(10))
        assert client.predict(SCENE).shape == tc.FUTURE_SHAPE


def test_typed_batch_checks_every_count(fake):
    scenes = np.zeros((3,) + tc.SCENE_SHAPE)
    good = trajpred_pb2.SceneResult(trajectory=trajectory(10))
    with tc.Client(fake.target, retries=0) as client:
        fake.reply = trajpred_pb2.BatchPredictResponse(results=[good, good])
        with pytest.raises(tc.TrajpredError, match="the server answered 2 results for 3 scenes"):
            client.batch_predict(scenes)
        fake.reply = trajpred_pb2.BatchPredictResponse(
            results=[good, trajpred_pb2.SceneResult(trajectory=trajectory(3)), good])
        with pytest.raises(tc.TrajpredError, match=r"results\[1\].trajectory holds 3 points"):
            client.batch_predict(scenes)
        fake.reply = trajpred_pb2.BatchPredictResponse(
            results=[good, good, trajpred_pb2.SceneResult()])
        with pytest.raises(tc.TrajpredError,
                           match=r"results\[2\] with neither a trajectory nor an error"):
            client.batch_predict(scenes)
        fake.reply = trajpred_pb2.BatchPredictResponse(results=[good] * 3)
        assert client.batch_predict(scenes).trajectories.shape == (3, 10, 2)


def test_packed_unary_checks_every_count(fake):
    scenes = np.zeros((3,) + tc.SCENE_SHAPE)
    with tc.Client(fake.target, retries=0, wire="packed") as client:
        fake.reply = trajpred_pb2.PredictResponse(packed_trajectory=packed_futures(1, 3))
        with pytest.raises(tc.TrajpredError, match="1 packed futures in 48 bytes for 1 scenes"):
            client.predict(SCENE)
        fake.reply = trajpred_pb2.BatchPredictResponse(packed_trajectories=packed_futures(2, 20))
        with pytest.raises(tc.TrajpredError, match="2 packed futures in 320 bytes for 3 scenes"):
            client.batch_predict(scenes)
        error = trajpred_pb2.SceneError(code=3, message="scenes[1] slot 2: x is NaN", scene=1)
        outside = trajpred_pb2.SceneError(code=3, message="scenes[3]: x is NaN", scene=3)
        fake.reply = trajpred_pb2.BatchPredictResponse(packed_trajectories=packed_futures(3, 30),
                                                       packed_errors=[error, outside])
        with pytest.raises(tc.TrajpredError,
                           match=r"packed_errors\[1\] for scene 3, not one of the 3 scenes sent"):
            client.batch_predict(scenes)
        fake.reply = trajpred_pb2.BatchPredictResponse(packed_trajectories=packed_futures(3, 30),
                                                       packed_errors=[error, error])
        with pytest.raises(tc.TrajpredError, match=r"packed_errors\[1\] for scene 1 again"):
            client.batch_predict(scenes)
        # A refused scene's row is NaN, as in the typed form, whatever the server put there.
        fake.reply = trajpred_pb2.BatchPredictResponse(packed_trajectories=packed_futures(3, 30),
                                                       packed_errors=[error])
        result = client.batch_predict(scenes)
        assert list(result.errors) == [1] and np.isnan(result.trajectories[1]).all()
        assert not np.isnan(result.trajectories[[0, 2]]).any()
        with pytest.raises(tc.InvalidArgument):
            result.raise_for_errors()


def stream_once(fake, result, wire="typed"):
    fake.results = [result]
    with tc.Client(fake.target, wire=wire) as client:
        return list(client.stream([(7, 0, [(3, 1, 0.0, 0.0)])]))


def prediction(vehicle, points=10, neighbours=9):
    return stream_pb2.VehiclePrediction(vehicle_id=vehicle, future=trajectory(points),
                                        neighbour_ids=[-1] * neighbours)


def incomplete(vehicle, neighbours=9):
    return stream_pb2.IncompleteVehicle(vehicle_id=vehicle, reason="slot 1 (left-lane "
                                        "preceding) is empty", neighbour_ids=[-1] * neighbours)


def test_typed_stream_results_check_every_count(fake):
    def result(predictions=(), incompletes=()):
        return stream_pb2.FrameResult(frame_id=7, predictions=predictions, incomplete=incompletes)

    (ok,) = stream_once(fake, result([prediction(3)], [incomplete(3), incomplete(5)]))
    assert ok.predictions[3].future.shape == tc.FUTURE_SHAPE and sorted(ok.incomplete) == [3, 5]
    for bad, message in [
            (result([prediction(3), prediction(5, points=3)]),
             r"frame 7: predictions\[1\].future holds 3 points, a future has 10"),
            (result([prediction(3, neighbours=8)]),
             r"frame 7: predictions\[0\].neighbour_ids holds 8 ids, a scene has 9 slots"),
            (result([prediction(3), prediction(3)]),
             "frame 7: predictions holds vehicle 3 more than once"),
            (result(incompletes=[incomplete(5, neighbours=0)]),
             r"frame 7: incomplete\[0\].neighbour_ids holds 0 ids"),
            (result(incompletes=[incomplete(5), incomplete(5)]),
             "frame 7: incomplete holds vehicle 5 more than once")]:
        with pytest.raises(tc.TrajpredError, match=message):
            stream_once(fake, bad)


def test_packed_stream_results_name_a_repeated_vehicle(fake):
    ids = np.array([3, 3], dtype="<i4").tobytes()
    neighbours = np.full((2, 9), -1, dtype="<i4").tobytes()
    masks = np.array([0x1ff, 0x1ff], dtype="<u4").tobytes()
    predictions = stream_pb2.PackedPredictions(count=2, vehicle_ids=ids,
                                               futures=np.zeros((2, 10, 2)).tobytes(),
                                               neighbour_ids=neighbours, fallback=b"\0\0",
                                               slot_masks=masks)
    with pytest.raises(tc.TrajpredError,
                       match="frame 7: packed_predictions holds vehicle 3 more than once"):
        stream_once(fake, stream_pb2.FrameResult(frame_id=7, packed_predictions=predictions),
                    wire="packed")
    incompletes = stream_pb2.PackedIncomplete(count=2, vehicle_ids=ids, neighbour_ids=neighbours,
                                              reason_index=np.zeros(2, dtype="<i4").tobytes(),
                                              reasons=["slot 1 (left-lane preceding) is empty"])
    with pytest.raises(tc.TrajpredError,
                       match="frame 7: packed_incomplete holds vehicle 3 more than once"):
        stream_once(fake, stream_pb2.FrameResult(frame_id=7, packed_incomplete=incompletes),
                    wire="packed")


@pytest.mark.parametrize("wire", ["typed", "packed"])
def test_frames_must_be_k_by_4_on_either_wire(fake, wire):
    fake.results = [stream_pb2.FrameResult(frame_id=1)]
    with tc.Client(fake.target, wire=wire) as client:
        # 12 values: as [3, 4] they would be three wrong vehicles.
        for vehicles, shape in [(np.arange(12.0).reshape(4, 3), r"\(4, 3\)"),
                                ([(1, 1, 0.0)] * 4, r"\(4, 3\)"),
                                (np.arange(4.0), r"\(4,\)")]:
            with pytest.raises(ValueError, match=r"frames\[0\]: .*vehicles: expected shape "
                               r"\(k, 4\) \(id, lane, x, y\), got " + shape):
                list(client.stream([(1, 0, vehicles)]))
        with pytest.raises(ValueError, match="ids and lanes must be 32-bit integers"):
            list(client.stream([(1, 0, [(1.5, 1, 0.0, 0.0)])]))
        assert [r.frame_id for r in client.stream([(1, 0, np.array([[1, 1, 0.0, 0.0]]))])] == [1]
        assert [r.frame_id for r in client.stream([(1, 0, [])])] == [1]
        vehicles = ((i, 1, 0.0, 10.0 * i) for i in range(1, 3))
        assert [r.frame_id for r in client.stream([(1, 0, vehicles)])] == [1]


SPEED = trajpred_pb2.RangeExcess(quantity="ego_speed_mps", value=23.1, trained_low=9.2,
                                 trained_high=18.8)


def test_answers_outside_the_trained_range_are_exposed_and_warned(fake):
    with tc.Client(fake.target, retries=0) as client:
        fake.reply = trajpred_pb2.PredictResponse(trajectory=trajectory(10))
        future, excess = client.predict(SCENE, return_range=True)
        assert future.shape == tc.FUTURE_SHAPE and excess == ()
        fake.reply = trajpred_pb2.PredictResponse(trajectory=trajectory(10),
                                                  outside_trained_range=True,
                                                  range_excess=[SPEED])
        with pytest.warns(tc.OutsideTrainedRangeWarning,
                          match=r"ego_speed_mps 23.10 is outside the model's trained range "
                                r"\[9.20, 18.80\]"):
            future, model, excess = client.predict(SCENE, return_model=True, return_range=True)
        assert excess == (tc.RangeExcess("ego_speed_mps", 23.1, 9.2, 18.8),)
        good = trajpred_pb2.SceneResult(trajectory=trajectory(10))
        flagged = trajpred_pb2.SceneResult(trajectory=trajectory(10), outside_trained_range=True,
                                           range_excess=[SPEED])
        fake.reply = trajpred_pb2.BatchPredictResponse(results=[good, flagged])
        with pytest.warns(tc.OutsideTrainedRangeWarning, match=r"1 scene\(s\)"):
            batch = client.batch_predict(np.zeros((2,) + tc.SCENE_SHAPE))
        assert list(batch.outside_trained_range) == [1]
        assert batch.outside_trained_range[1][0].value == 23.1
    with tc.Client(fake.target, retries=0, wire="packed") as client:
        # Bits 0 and 2: speed and lateral speed; the packed form carries no values.
        fake.reply = trajpred_pb2.BatchPredictResponse(
            packed_trajectories=packed_futures(2, 20), packed_outside_trained_range=b"\5\0")
        with pytest.warns(tc.OutsideTrainedRangeWarning):
            batch = client.batch_predict(np.zeros((2,) + tc.SCENE_SHAPE))
        assert [e.quantity for e in batch.outside_trained_range[0]] == [
            "ego_speed_mps", "ego_lateral_speed_mps"]
        assert np.isnan(batch.outside_trained_range[0][0].value)
        assert 1 not in batch.outside_trained_range


def test_stream_predictions_carry_the_range_flag_in_either_form(fake):
    typed = prediction(3)
    typed.outside_trained_range = True
    typed.range_excess.append(SPEED)
    [r] = stream_once(fake, stream_pb2.FrameResult(frame_id=7, predictions=[typed]))
    assert r.predictions[3].outside_trained_range
    assert r.predictions[3].range_excess[0].trained_high == 18.8
    packed = stream_pb2.PackedPredictions(
        count=2, vehicle_ids=np.array([3, 4], dtype="<i4").tobytes(),
        futures=np.zeros((2, 10, 2)).tobytes(),
        neighbour_ids=np.full((2, 9), -1, dtype="<i4").tobytes(), fallback=b"\0\0",
        slot_masks=np.array([0x1ff, 0x1ff], dtype="<u4").tobytes(),
        outside_trained_range=b"\0\2")
    [r] = stream_once(fake, stream_pb2.FrameResult(frame_id=7, packed_predictions=packed),
                      wire="packed")
    assert not r.predictions[3].outside_trained_range
    assert [e.quantity for e in r.predictions[4].range_excess] == ["ego_acceleration_mps2"]
    packed.outside_trained_range = b"\0"
    with pytest.raises(tc.TrajpredError,
                       match="frame 7: packed_predictions.outside_trained_range holds 1 bytes"):
        stream_once(fake, stream_pb2.FrameResult(frame_id=7, packed_predictions=packed),
                    wire="packed")
