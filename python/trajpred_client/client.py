"""The trajpred.v1 client: numpy scenes in metres in, numpy futures out, typed errors."""
import dataclasses
import json
import random
import time
import warnings
from typing import Dict, Iterable, Iterator, List, Optional, Tuple, Union

import grpc
import numpy as np

from . import errors
from ._proto.grpc.health.v1 import health_pb2, health_pb2_grpc
from ._proto.trajpred.v1 import stream_pb2, stream_pb2_grpc, trajpred_pb2, trajpred_pb2_grpc

SCENE_SHAPE = (9, 16, 2)  # slots in the order of docs/API.md, 16 points 0.2 s apart, (x, y) m
FUTURE_SHAPE = (10, 2)  # t+0.5 s ... t+5.0 s, (x, y) m, the caller's frame
_RETRYABLE = (grpc.StatusCode.UNAVAILABLE, grpc.StatusCode.RESOURCE_EXHAUSTED)
_LB_POLICIES = ("auto", "round_robin", "pick_first")
_WIRES = ("typed", "packed")
_LE_F64 = np.dtype("<f8")  # the packed form: little-endian float64
# As trajpred-client: a replica that went away is tried again at most 2 s after its last failed
# connect (gRPC's default grows to 120 s, leaving a restarted replica idle for minutes).
_MAX_RECONNECT_BACKOFF_MS = 2000


def auto_lb_policy(target: str) -> str:
    """round_robin for a dns: name (a headless Service resolves to every replica) and for an
    ipv4:/ipv6: list of several addresses; pick_first otherwise (host:port, one address)."""
    if target.startswith("dns:"):
        return "round_robin"
    if target.startswith(("ipv4:", "ipv6:")) and "," in target:
        return "round_robin"
    return "pick_first"


def _service_config(lb_policy: str) -> str:
    # With round_robin the channel watches each replica's health and sends nothing to one that
    # is NOT_SERVING (draining); retries stay in _call, which already bounds them by the timeout.
    config = {"loadBalancingConfig": [{lb_policy: {}}]}
    if lb_policy == "round_robin":
        config["healthCheckConfig"] = {"serviceName": "trajpred.v1.TrajectoryPredictor"}
    return json.dumps(config)


@dataclasses.dataclass(frozen=True)
class TlsConfig:
    """TLS to the server. ca: PEM file of the server's CA (None: the system's roots);
    cert/key: PEM files of a client certificate (mTLS); server_name: the name to check in the
    server's certificate instead of the target's host."""

    ca: Optional[str] = None
    cert: Optional[str] = None
    key: Optional[str] = None
    server_name: Optional[str] = None


@dataclasses.dataclass(frozen=True)
class ModelRef:
    name: str
    version: str  # SHA-256 of the weights file
    architecture: str


@dataclasses.dataclass(frozen=True)
class ModelInfo:
    name: str
    is_default: bool
    loaded: bool
    architecture: str
    version: str
    source_path: str
    loaded_at_unix_ms: int
    metadata: Dict[str, str]
    reloads: int
    reload_failures: int
    last_reload_error: str
    last_reload_error_unix_ms: int


# The packed range flags' bits (docs/API.md): bit q set = _RANGE_QUANTITIES[q] outside.
_RANGE_QUANTITIES = ("ego_speed_mps", "ego_acceleration_mps2", "ego_lateral_speed_mps")


@dataclasses.dataclass(frozen=True)
class RangeExcess:
    """One quantity of a scene's ego outside the range the model was trained on (its metadata
    trained_range): the answer is an extrapolation. value and the bounds are NaN in answers of
    the packed wire, which carries only which quantities are outside."""

    quantity: str  # "ego_speed_mps", "ego_acceleration_mps2" or "ego_lateral_speed_mps"
    value: float  # the scene's
    trained_low: float  # the 0.5th percentile of the training pieces
    trained_high: float  # the 99.5th


class OutsideTrainedRangeWarning(UserWarning):
    """Issued (warnings.warn) when an answer's scene is outside the model's trained range."""


@dataclasses.dataclass
class BatchResult:
    """trajectories[i] is scene i's future ([n, 10, 2]; NaN where errors has i); errors maps
    the index of each refused scene to its exception (an InvalidArgument with scene, slot,
    point); model is the one version every trajectory comes from; outside_trained_range maps
    the index of each answered scene whose ego is outside the model's trained range to its
    RangeExcess tuple."""

    trajectories: np.ndarray
    errors: Dict[int, errors.TrajpredError]
    model: ModelRef
    outside_trained_range: Dict[int, Tuple[RangeExcess, ...]] = dataclasses.field(
        default_factory=dict)

    def raise_for_errors(self):
        """Raises the first scene's error, if any."""
        if self.errors:
            raise self.errors[min(self.errors)]


@dataclasses.dataclass(frozen=True)
class VehiclePrediction:
    future: np.ndarray  # [10, 2] metres, the caller's frame
    neighbour_ids: Tuple[int, ...]  # slot order, index 4 the vehicle itself, -1 empty
    model: ModelRef
    fallback: bool  # answered by the stream's fallback model
    slot_mask: int  # the slots the answer read: bit s = neighbour_ids[s] (0x1ff all, 0x010 alone)
    # Each quantity of the vehicle's motion outside its model's trained range; empty: inside.
    range_excess: Tuple[RangeExcess, ...] = ()

    @property
    def outside_trained_range(self) -> bool:
        return bool(self.range_excess)


@dataclasses.dataclass(frozen=True)
class FrameResult:
    """One answered frame. error is set (an exception, not raised) when the frame was refused;
    the stream goes on."""

    frame_id: int
    time_us: int
    predictions: Dict[int, VehiclePrediction]  # by vehicle id
    incomplete: Dict[int, str]  # vehicle id -> why it was not predicted by the model
    model: Optional[ModelRef]
    skipped_frames: int
    skipped_frame_ids: Tuple[int, ...]
    tracked_vehicles: int
    error: Optional[errors.TrajpredError] = None


# A frame for stream(): (frame_id, time_us, vehicles), vehicles an iterable of
# (id, lane, x, y) or an array [k, 4] of them, in metres in a fixed road frame.
Frame = Tuple[int, int, Union[np.ndarray, Iterable[Tuple[int, int, float, float]]]]


class Client:
    """A connection to a trajpred server.

    target: "host:port" or any gRPC target URI ("dns:///name:port", "ipv4:a:p,b:q"). lb_policy:
    how calls spread over the target's addresses, "round_robin", "pick_first" or "auto"
    (round_robin for dns: names and lists of several addresses; see auto_lb_policy). token: the bearer token (--auth_token_file on the server). tls: None
    for plaintext, True for TLS with the system's roots, or a TlsConfig. timeout: seconds each
    unary call may take in all, retries and their waits included (a deadline). retries: how
    many more attempts a call that failed with UNAVAILABLE or RESOURCE_EXHAUSTED gets, waiting
    backoff, 2 x backoff, ... (at most max_backoff, with jitter) in between. model: the default
    registry name for calls that name none ("" is the server's default). wire: "typed" sends
    scenes as Point messages; "packed" sends and receives them as one float64 byte string each
    way (PackedScenes/PackedTrajectories, the same values to the bit, less to parse).
    """

    def __init__(self, target: str = "127.0.0.1:50051", token: Optional[str] = None,
                 tls: Union[None, bool, TlsConfig] = None, timeout: float = 10.0,
                 retries: int = 3, backoff: float = 0.05, max_backoff: float = 1.0,
                 model: str = "", lb_policy: str = "auto", wire: str = "typed"):
        if wire not in _WIRES:
            raise ValueError(f"wire: must be one of {', '.join(_WIRES)}, got {wire!r}")
        self.wire = wire
        if lb_policy not in _LB_POLICIES:
            raise ValueError(f"lb_policy: must be one of {', '.join(_LB_POLICIES)}, got "
                             f"{lb_policy!r}")
        if lb_policy == "auto":
            lb_policy = auto_lb_policy(target)
        self.lb_policy = lb_policy
        if timeout is not None and timeout <= 0:
            raise ValueError(f"timeout: must be > 0 seconds, got {timeout}")
        if retries < 0:
            raise ValueError(f"retries: must be >= 0, got {retries}")
        self.timeout, self.retries = timeout, retries
        self.backoff, self.max_backoff = backoff, max_backoff
        self.model = model
        self._metadata = (("authorization", f"Bearer {token}"),) if token else ()
        options = [("grpc.max_receive_message_length", 256 << 20),
                   ("grpc.service_config", _service_config(lb_policy)),
                   ("grpc.max_reconnect_backoff_ms", _MAX_RECONNECT_BACKOFF_MS)]
        if tls is None or tls is False:
            self._channel = grpc.insecure_channel(target, options=options)
        else:
            cfg = TlsConfig() if tls is True else tls
            credentials = grpc.ssl_channel_credentials(
                root_certificates=_read(cfg.ca, "tls.ca"),
                private_key=_read(cfg.key, "tls.key"),
                certificate_chain=_read(cfg.cert, "tls.cert"))
            if cfg.server_name:
                options.append(("grpc.ssl_target_name_override", cfg.server_name))
            self._channel = grpc.secure_channel(target, credentials, options=options)
        self._predictor = trajpred_pb2_grpc.TrajectoryPredictorStub(self._channel)
        self._stream = stream_pb2_grpc.SceneStreamStub(self._channel)
        self._health = health_pb2_grpc.HealthStub(self._channel)

    def close(self):
        self._channel.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def predict(self, scene, model: Optional[str] = None, return_model: bool = False,
                return_range: bool = False):
        """scene: [9, 16, 2] metres → the ego's future [10, 2], then its ModelRef when
        return_model, then when return_range the tuple of RangeExcess of the quantities outside
        the model's trained range (empty: inside, or a model that records no range). A scene
        outside also issues an OutsideTrainedRangeWarning."""
        scene = np.asarray(scene)
        if self.wire == "packed":
            request = trajpred_pb2.PredictRequest(
                model=self._model(model), packed_scene=_packed_pb(scene[None], "scene"),
                packed_response=True)
            reply = self._call(self._predictor.Predict, request)
            future = _unpack(reply.packed_trajectory, 1)[0]
        else:
            request = trajpred_pb2.PredictRequest(model=self._model(model),
                                                  scene=_scene_pb(scene, "scene"))
            reply = self._call(self._predictor.Predict, request)
            future = _future(reply.trajectory.points, "trajectory")
        # Predict answers the flag and its values typed on either wire.
        excess = _range_excess(reply.range_excess)
        _warn_outside("the scene", excess)
        out = (future,) + ((_model_ref(reply.model),) if return_model else ()) + (
            (excess,) if return_range else ())
        return out if len(out) > 1 else future

    def batch_predict(self, scenes, model: Optional[str] = None) -> BatchResult:
        """scenes: [n, 9, 16, 2] metres (or a sequence of [9, 16, 2]) → a BatchResult. A bad
        scene fails only itself; call-level errors (unknown model, too many scenes, queue full)
        raise."""
        scenes = np.asarray(scenes, dtype=np.float64)
        if scenes.ndim != 4 or scenes.shape[1:] != SCENE_SHAPE:
            raise ValueError(f"scenes: expected shape (n, 9, 16, 2), got {scenes.shape}")
        if self.wire == "packed":
            request = trajpred_pb2.BatchPredictRequest(
                model=self._model(model), packed_scenes=_packed_pb(scenes, "scenes"),
                packed_response=True)
            reply = self._call(self._predictor.BatchPredict, request)
            trajectories = _unpack(reply.packed_trajectories, len(scenes)).copy()
            errs = {}
            for k, e in enumerate(reply.packed_errors):
                if not 0 <= e.scene < len(scenes):
                    raise errors.TrajpredError(
                        f"the server answered packed_errors[{k}] for scene {e.scene}, not one of "
                        f"the {len(scenes)} scenes sent")
                if e.scene in errs:
                    raise errors.TrajpredError(
                        f"the server answered packed_errors[{k}] for scene {e.scene} again")
                errs[e.scene] = _scene_error(e, e.scene)
            trajectories[list(errs)] = np.nan  # as the typed form: NaN where refused
            outside = _packed_outside(reply.packed_outside_trained_range, len(scenes))
            _warn_batch(outside)
            return BatchResult(trajectories, errs, _model_ref(reply.model), outside)
        request = trajpred_pb2.BatchPredictRequest(
            model=self._model(model),
            scenes=[_scene_pb(s, f"scenes[{i}]") for i, s in enumerate(scenes)])
        reply = self._call(self._predictor.BatchPredict, request)
        if len(reply.results) != len(scenes):
            raise errors.TrajpredError(f"the server answered {len(reply.results)} results for "
                                       f"{len(scenes)} scenes")
        trajectories = np.full((len(scenes),) + FUTURE_SHAPE, np.nan)
        errs = {}
        outside = {}
        for i, r in enumerate(reply.results):
            kind = r.WhichOneof("result")
            if kind == "trajectory":
                trajectories[i] = _future(r.trajectory.points, f"results[{i}].trajectory")
                if r.outside_trained_range:
                    outside[i] = _range_excess(r.range_excess)
            elif kind == "error":
                errs[i] = _scene_error(r.error, i)
            else:
                raise errors.TrajpredError(
                    f"the server answered results[{i}] with neither a trajectory nor an error")
        _warn_batch(outside)
        return BatchResult(trajectories, errs, _model_ref(reply.model), outside)

    def stream(self, frames: Iterable[Frame], model: Optional[str] = None,
               fallback_model: str = "", timeout: Optional[float] = None
               ) -> Iterator[FrameResult]:
        """Streams road frames (see Frame) and yields one FrameResult per answered frame, as
        they come. The server predicts the newest frame when it is free and reports the others
        as skipped; frames are read from `frames` as gRPC sends them, so a generator that waits
        for the previous result gives a lock-step replay. No retries: a failed stream raises."""
        config = stream_pb2.StreamConfig(model=self._model(model), fallback_model=fallback_model,
                                         packed_results=self.wire == "packed",
                                         packed_incomplete=self.wire == "packed")
        # gRPC reads `frames` on its own thread and only cancels the call when that raises: the
        # exception is kept to be raised here instead of a bare CANCELLED.
        failure = []

        def requests():
            yield stream_pb2.StreamRequest(config=config)
            try:
                for k, frame in enumerate(frames):
                    yield stream_pb2.StreamRequest(
                        frame=_frame_pb(k, frame, packed=self.wire == "packed"))
            except Exception as e:
                failure.append(e)
                raise

        call = self._stream.StreamScene(requests(), timeout=timeout, metadata=self._metadata)
        try:
            for r in call:
                yield _frame_result(r)
        except grpc.RpcError as e:
            if failure:
                raise failure[0] from None
            raise errors.from_rpc_error(e) from None
        finally:
            call.cancel()

    def model_info(self, model: Optional[str] = None) -> ModelInfo:
        reply = self._call(self._predictor.GetModelInfo,
                           trajpred_pb2.GetModelInfoRequest(model=self._model(model)))
        return _model_info(reply.info)

    def list_models(self) -> List[ModelInfo]:
        """Every registry entry, sorted by name; the default one has is_default."""
        reply = self._call(self._predictor.ListModels, trajpred_pb2.ListModelsRequest())
        return [_model_info(m) for m in reply.models]

    def health(self, service: str = "") -> str:
        """The grpc.health.v1 status name: "SERVING", "NOT_SERVING", ..."""
        reply = self._call(self._health.Check, health_pb2.HealthCheckRequest(service=service))
        return health_pb2.HealthCheckResponse.ServingStatus.Name(reply.status)

    def _model(self, model):
        return self.model if model is None else model

    def _call(self, method, request):
        deadline = None if self.timeout is None else time.monotonic() + self.timeout
        wait = self.backoff
        for attempt in range(self.retries + 1):
            remaining = None if deadline is None else deadline - time.monotonic()
            if remaining is not None and remaining <= 0:
                raise errors.DeadlineExceeded(f"the {self.timeout} s deadline passed")
            try:
                return method(request, timeout=remaining, metadata=self._metadata)
            except grpc.RpcError as e:
                if e.code() not in _RETRYABLE or attempt == self.retries:
                    raise errors.from_rpc_error(e) from None
                pause = random.uniform(0.5, 1.0) * min(wait, self.max_backoff)
                if deadline is not None and time.monotonic() + pause >= deadline:
                    raise errors.from_rpc_error(e) from None
                time.sleep(pause)
                wait *= 2


def _read(path, what):
    if path is None:
        return None
    try:
        with open(path, "rb") as f:
            return f.read()
    except OSError as e:
        raise ValueError(f"{what}: cannot read {path}: {e.strerror}") from None


def _scene_pb(scene, what):
    if scene.shape != SCENE_SHAPE:
        raise ValueError(f"{what}: expected shape {SCENE_SHAPE} (slots, points, x/y in metres), "
                         f"got {scene.shape}")
    Point, Track = trajpred_pb2.Point, trajpred_pb2.Track
    return trajpred_pb2.Scene(tracks=[Track(points=[Point(x=x, y=y) for x, y in track.tolist()])
                                      for track in scene])


def _packed_pb(scenes, what):
    if scenes.shape[1:] != SCENE_SHAPE:
        raise ValueError(f"{what}: expected shape {SCENE_SHAPE} (slots, points, x/y in metres), "
                         f"got {scenes.shape[1:]}")
    xy = np.ascontiguousarray(scenes, dtype=_LE_F64).tobytes()
    return trajpred_pb2.PackedScenes(count=len(scenes), xy=xy)


def _unpack(packed, n):
    if packed.count != n or len(packed.xy) != n * 10 * 2 * _LE_F64.itemsize:
        raise errors.TrajpredError(
            f"the server answered {packed.count} packed futures in {len(packed.xy)} bytes for "
            f"{n} scenes (does it know the packed form?)")
    return np.frombuffer(packed.xy, dtype=_LE_F64).reshape((n,) + FUTURE_SHAPE)


def _scene_error(e, i):
    return errors.from_wire_code(e.code, e.message, scene=i,
                                 slot=e.slot if e.slot > 0 else None,
                                 point=e.point if e.point >= 0 else None)


def _vehicle_rows(vehicles):
    """A frame's vehicles as float64 [k, 4] (id, lane, x, y), ids and lanes checked to be
    32-bit integers: the same checks whichever wire form carries them."""
    if not isinstance(vehicles, np.ndarray):
        vehicles = list(vehicles)  # any iterable, a generator too
    rows = np.asarray(vehicles, dtype=np.float64)
    if rows.size == 0:
        return rows.reshape(0, 4)
    if rows.ndim != 2 or rows.shape[1] != 4:
        raise ValueError(f"vehicles: expected shape (k, 4) (id, lane, x, y), got {rows.shape}")
    ids = rows[:, :2]
    if not (np.isfinite(ids).all() and (ids == np.round(ids)).all()
            and (np.abs(ids) < 2**31).all()):
        raise ValueError("ids and lanes must be 32-bit integers")
    return rows


def _frame_pb(k, frame, packed=False):
    try:
        frame_id, time_us, vehicles = frame
        rows = _vehicle_rows(vehicles)
        if packed:
            return stream_pb2.SceneFrame(
                frame_id=int(frame_id), time_us=int(time_us),
                packed_vehicles=stream_pb2.PackedVehicles(
                    count=len(rows), id_lane=rows[:, :2].astype("<i4").tobytes(),
                    xy=np.ascontiguousarray(rows[:, 2:], dtype=_LE_F64).tobytes()))
        Vehicle = stream_pb2.VehicleObservation
        return stream_pb2.SceneFrame(
            frame_id=int(frame_id), time_us=int(time_us),
            vehicles=[Vehicle(id=int(i), lane=int(lane), x=x, y=y)
                      for i, lane, x, y in rows.tolist()])
    except (TypeError, ValueError) as e:
        raise ValueError(f"frames[{k}]: expected (frame_id, time_us, [(id, lane, x, y), ...]): "
                         f"{e}") from None


def _future(points, what):
    """A future's points as [10, 2]; an answer of another length raises naming `what`."""
    if len(points) != FUTURE_SHAPE[0]:
        raise errors.TrajpredError(f"{what} holds {len(points)} points, a future has "
                                   f"{FUTURE_SHAPE[0]} (the server's answer)")
    return np.array([(p.x, p.y) for p in points], dtype=np.float64)


def _model_ref(m):
    return ModelRef(m.name, m.version, m.architecture)


def _range_excess(excess):
    return tuple(RangeExcess(e.quantity, e.value, e.trained_low, e.trained_high)
                 for e in excess)


def _flag_excess(flags):
    """The RangeExcess tuple of one packed range-flags byte: quantities only, values NaN."""
    nan = float("nan")
    return tuple(RangeExcess(q, nan, nan, nan) for k, q in enumerate(_RANGE_QUANTITIES)
                 if flags & (1 << k))


# _flag_excess of every flags byte, built once: the tuples are immutable, so every answer with
# the same flags shares one.
_FLAG_EXCESS = tuple(_flag_excess(f) for f in range(256))


def _packed_outside(flags, n):
    """{scene index: RangeExcess tuple} of a packed answer's range flags; a server older than
    them sends none."""
    if len(flags) != n:
        return {}
    return {i: _FLAG_EXCESS[f] for i, f in enumerate(flags) if f}


def _warn_outside(what, excess):
    for e in excess:
        excess = (f"{e.quantity} is outside the model's trained range" if np.isnan(e.value) else
                  f"{e.quantity} {e.value:.2f} is outside the model's trained range "
                  f"[{e.trained_low:.2f}, {e.trained_high:.2f}]")
        warnings.warn(f"{what}: {excess}; the prediction is an extrapolation",
                      OutsideTrainedRangeWarning, stacklevel=3)


def _warn_batch(outside):
    if outside:
        warnings.warn(f"{len(outside)} scene(s) outside the model's trained range (scenes "
                      f"{sorted(outside)[:10]}): their predictions are extrapolations",
                      OutsideTrainedRangeWarning, stacklevel=3)


def _model_info(m):
    return ModelInfo(m.name, m.is_default, m.loaded, m.architecture, m.version, m.source_path,
                     m.loaded_at_unix_ms, dict(m.metadata), m.reloads, m.reload_failures,
                     m.last_reload_error, m.last_reload_error_unix_ms)


def _check_packed(r, message, n, arrays):
    """Raises naming `message`.field when an array (bytes, bytes per row) is not n rows long."""
    for name, (data, row) in arrays.items():
        if n < 0 or len(data) != n * row:
            raise errors.TrajpredError(
                f"frame {r.frame_id}: {message}.{name} holds {len(data)} bytes, count "
                f"{n} needs {max(n, 0) * row}")


def _by_vehicle(r, field, ids, values):
    """{id: value}; an id answered twice in `field` raises naming the frame."""
    out = dict(zip(ids, values))
    if len(out) != len(ids):
        repeated = next(v for v in ids if ids.count(v) > 1)
        raise errors.TrajpredError(
            f"frame {r.frame_id}: {field} holds vehicle {repeated} more than once")
    return out


def _neighbours(r, field, ids):
    if len(ids) != 9:
        raise errors.TrajpredError(
            f"frame {r.frame_id}: {field}.neighbour_ids holds {len(ids)} ids, a scene has 9 slots")
    return tuple(ids)


def _predictions(r):
    """FrameResult.predictions by vehicle id."""
    ids = [p.vehicle_id for p in r.predictions]
    return _by_vehicle(r, "predictions", ids, [
        VehiclePrediction(_future(p.future.points, f"frame {r.frame_id}: predictions[{i}].future"),
                          _neighbours(r, f"predictions[{i}]", p.neighbour_ids),
                          _model_ref(p.model), p.fallback, p.slot_mask,
                          _range_excess(p.range_excess))
        for i, p in enumerate(r.predictions)])


def _incomplete(r):
    """FrameResult.incomplete: vehicle id -> reason."""
    for i, v in enumerate(r.incomplete):
        _neighbours(r, f"incomplete[{i}]", v.neighbour_ids)
    return _by_vehicle(r, "incomplete", [v.vehicle_id for v in r.incomplete],
                       [v.reason for v in r.incomplete])


def _packed_predictions(r):
    """FrameResult.packed_predictions (StreamConfig.packed_results) by vehicle id. Each array
    is read from the message once and turned into Python values in one call: a field read
    inside the per-vehicle loop would copy the whole field per vehicle."""
    packed = r.packed_predictions
    n = packed.count
    vehicle_ids, slot_masks = packed.vehicle_ids, packed.slot_masks
    futures_xy, neighbour_ids, fallback = packed.futures, packed.neighbour_ids, packed.fallback
    _check_packed(r, "packed_predictions", n, {
        "vehicle_ids": (vehicle_ids, 4), "futures": (futures_xy, 10 * 2 * 8),
        "neighbour_ids": (neighbour_ids, 9 * 4), "fallback": (fallback, 1),
        "slot_masks": (slot_masks, 4)})
    ids = np.frombuffer(vehicle_ids, dtype="<i4").tolist()
    masks = np.frombuffer(slot_masks, dtype="<u4").tolist()
    futures = np.frombuffer(futures_xy, dtype=_LE_F64).reshape((n,) + FUTURE_SHAPE).copy()
    # A server older than the range flags sends none.
    flags = packed.outside_trained_range
    flags = flags if len(flags) else bytes(n)
    _check_packed(r, "packed_predictions", n, {"outside_trained_range": (flags, 1)})
    neighbours = np.frombuffer(neighbour_ids, dtype="<i4").reshape(n, 9).tolist()
    main, fallback_model = _model_ref(r.model), _model_ref(packed.fallback_model)
    return _by_vehicle(r, "packed_predictions", ids, [
        VehiclePrediction(future, tuple(nb), fallback_model if fb else main, bool(fb), mask,
                          _FLAG_EXCESS[f])
        for future, nb, fb, mask, f in zip(futures, neighbours, fallback, masks, flags)])


def _packed_incomplete(r):
    """FrameResult.packed_incomplete (StreamConfig.packed_incomplete): vehicle id -> reason."""
    packed = r.packed_incomplete
    n = packed.count
    _check_packed(r, "packed_incomplete", n, {
        "vehicle_ids": (packed.vehicle_ids, 4), "neighbour_ids": (packed.neighbour_ids, 9 * 4),
        "reason_index": (packed.reason_index, 4)})
    ids = np.frombuffer(packed.vehicle_ids, dtype="<i4")
    index = np.frombuffer(packed.reason_index, dtype="<i4")
    if n and (index.min() < 0 or index.max() >= len(packed.reasons)):
        raise errors.TrajpredError(
            f"frame {r.frame_id}: packed_incomplete.reason_index holds {int(index.min())}.."
            f"{int(index.max())}; reasons holds {len(packed.reasons)}")
    return _by_vehicle(r, "packed_incomplete", ids.tolist(),
                       [packed.reasons[k] for k in index.tolist()])


def _frame_result(r):
    error = errors.from_wire_code(r.error.code, r.error.message) if r.HasField("error") else None
    return FrameResult(
        frame_id=r.frame_id, time_us=r.time_us,
        predictions=(_packed_predictions(r) if r.HasField("packed_predictions")
                     else _predictions(r)),
        incomplete=_packed_incomplete(r) if r.HasField("packed_incomplete") else _incomplete(r),
        model=_model_ref(r.model) if r.HasField("model") else None,
        skipped_frames=r.skipped_frames, skipped_frame_ids=tuple(r.skipped_frame_ids),
        tracked_vehicles=r.tracked_vehicles, error=error)
