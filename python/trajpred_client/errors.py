"""Typed exceptions, one per gRPC status code the trajpred.v1 API documents.

Every exception is a TrajpredError carrying `code` (a grpc.StatusCode) and `details` (the
server's message). InvalidArgument also carries `scene`, `slot` and `point` when the message
names them (they are None otherwise).
"""
import re

import grpc


class TrajpredError(Exception):
    """A failed call; subclasses name the gRPC status."""

    code = grpc.StatusCode.UNKNOWN

    def __init__(self, details, code=None):
        super().__init__(details)
        self.details = details
        if code is not None:
            self.code = code

    def __str__(self):
        return f"{self.code.name}: {self.details}"


class InvalidArgument(TrajpredError, ValueError):
    """A malformed scene or frame, or a bad request (e.g. too many scenes in a batch)."""

    code = grpc.StatusCode.INVALID_ARGUMENT
    # "scene slot 9 (...) point 3: x is NaN", "scenes[7] slot 3 (...) point 3: ...".
    _WHERE = re.compile(r"scenes?(?:\[(\d+)\])?(?: slot (\d+))?(?: \([^)]*\))?(?: point (\d+))?")

    def __init__(self, details, scene=None, slot=None, point=None):
        super().__init__(details)
        m = self._WHERE.search(details)
        if m:
            scene = scene if scene is not None else _int(m.group(1))
            slot = slot if slot is not None else _int(m.group(2))
            point = point if point is not None else _int(m.group(3))
        self.scene, self.slot, self.point = scene, slot, point


class NotFound(TrajpredError):
    """An unknown model name."""

    code = grpc.StatusCode.NOT_FOUND


class Unavailable(TrajpredError):
    """The model has no weights yet, the server is draining or cannot be reached."""

    code = grpc.StatusCode.UNAVAILABLE


class ResourceExhausted(TrajpredError):
    """The server's queue is full, a message is too large, or too many streams are open."""

    code = grpc.StatusCode.RESOURCE_EXHAUSTED


class DeadlineExceeded(TrajpredError):
    """The call's deadline passed before it was answered."""

    code = grpc.StatusCode.DEADLINE_EXCEEDED


class Cancelled(TrajpredError):
    """The call was cancelled, by the caller or by a server shutting down."""

    code = grpc.StatusCode.CANCELLED


class Unauthenticated(TrajpredError):
    """The server requires a bearer token and the call lacks the right one."""

    code = grpc.StatusCode.UNAUTHENTICATED


_BY_CODE = {c.code: c for c in (InvalidArgument, NotFound, Unavailable, ResourceExhausted,
                                DeadlineExceeded, Cancelled, Unauthenticated)}


def _int(s):
    return None if s is None else int(s)


def from_code(code, details):
    """The exception for a grpc.StatusCode."""
    cls = _BY_CODE.get(code)
    return cls(details) if cls else TrajpredError(details, code)


def from_rpc_error(e):
    """The exception for a grpc.RpcError."""
    return from_code(e.code(), e.details() or "")


def from_wire_code(code, details, **where):
    """The exception for a google.rpc.Code number, as SceneError and FrameError carry."""
    status = next((s for s in grpc.StatusCode if s.value[0] == code), grpc.StatusCode.UNKNOWN)
    if status == grpc.StatusCode.INVALID_ARGUMENT:
        return InvalidArgument(details, **where)
    return from_code(status, details)
