"""A corridor cut into sections along the road, each streamed on a SceneStream of its own, the
answers merged back into one FrameResult per frame: the Python side of `trajpred-client replay
--sections=N --halo_m=H`, so that one long corridor can be served by several replicas.

    plan = SectionPlan.for_frames(frames, sections=3, halo_m=200)
    with SectionedClient("ipv4:10.0.0.1:50051,10.0.0.2:50051,10.0.0.3:50051", plan) as c:
        for result in c.stream(frames):
            ...  # result.predictions: every vehicle, each from the section that owns it

The corridor is [lo, hi] of the longitudinal coordinate (a frame's y, metres). Section k owns
[lo + k·w, lo + (k+1)·w) for w = (hi − lo) / N (the last one also owns hi; positions beyond the
corridor belong to the first or the last section) and its stream carries every vehicle within
halo_m of that range, its span. Each vehicle's answer is taken from the section that owns it in
that frame; the vehicles of a section's halo are answered by it too, and those answers dropped.

When the answers equal one stream's. The server answers a vehicle from what its own stream has
seen: the neighbour search over the stream's frame, which has no distance limit
(model/scene/neighbours.h: a vehicle's nearest in a lane is found however far away it is), and
each vehicle's 3 s history built from the stream's own past frames. A section therefore answers a
vehicle it owns as one stream over the whole corridor does only if each of the nine vehicles the
search finds for it in the whole frame (the vehicle itself included) was within the section's span
in every frame of the last HALO_WINDOW_S seconds: then the section's frame yields the same
neighbours and its stream holds the same samples of their histories. In dense traffic that is the
reach of the farthest neighbour (a side lane's preceding or following vehicle, about 75 m) plus
the distance a vehicle covers in HALO_WINDOW_S (126 m at 36 m/s): DEFAULT_HALO_M. Sparse traffic
(a lane whose nearest vehicle is farther than the halo) or a halo too short gives answers that
differ from one stream's, without any error: size the halo for the traffic.

Targets: a list of replicas ("ipv4:A:P,B:Q", "ipv6:[A]:P,[B]:Q" or "HOST:P,HOST:Q") is shuffled
per SectionedClient and section k gets a channel of its own to the k-th address (round robin over
the shuffled list), so that sections spread over the replicas and separate clients do not all
start on the same one; any other target (one address, a dns: name) serves every section, each on
its own channel. No reconnects: a section whose stream fails ends the merged stream with its error.
"""
import math
import queue
import random
import threading
from typing import Iterable, Iterator, List, Optional

import numpy as np

from .client import Client, Frame, FrameResult, _vehicle_rows

# How long each of an owned vehicle's nine vehicles must have stayed within the section's span:
# the model's 3 s history and the 0.5 s gap a history may interpolate across (the server's
# default maximum gap).
HALO_WINDOW_S = 3.5
# The default halo: in dense motorway traffic the farthest of the eight neighbours is within about
# 75 m, and its history lies behind it by HALO_WINDOW_S at 36 m/s (130 km/h): 126 m.
DEFAULT_HALO_M = 200.0

_END = object()  # a section's stream ended


class SectionPlan:
    """N sections of the corridor [lo, hi] (metres along the road) with a halo of halo_m."""

    def __init__(self, sections: int, lo: float, hi: float, halo_m: float = DEFAULT_HALO_M):
        if not isinstance(sections, int) or sections < 1:
            raise ValueError(f"sections: must be an integer >= 1, got {sections!r}")
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise ValueError(f"the corridor [lo, hi] must be finite with lo <= hi, got "
                             f"[{lo}, {hi}]")
        if not (math.isfinite(halo_m) and halo_m >= 0):
            raise ValueError(f"halo_m: must be finite and >= 0, got {halo_m}")
        self.sections, self.lo, self.hi, self.halo_m = sections, float(lo), float(hi), halo_m
        self.width = (self.hi - self.lo) / sections

    @classmethod
    def for_frames(cls, frames: Iterable[Frame], sections: int,
                   halo_m: float = DEFAULT_HALO_M) -> "SectionPlan":
        """The plan of the longitudinal extent of every vehicle of `frames`; ValueError when
        they hold none."""
        lo, hi = math.inf, -math.inf
        for _, _, vehicles in frames:
            rows = _vehicle_rows(vehicles)
            if len(rows):
                lo, hi = min(lo, float(rows[:, 3].min())), max(hi, float(rows[:, 3].max()))
        if lo > hi:
            raise ValueError("frames: no vehicle to cut into sections")
        return cls(sections, lo, hi, halo_m)

    def owner(self, y) -> np.ndarray:
        """The section owning each longitudinal position of `y` (metres)."""
        y = np.asarray(y, dtype=np.float64)
        if not self.width > 0:
            return np.zeros(y.shape, dtype=np.int64)
        k = np.floor((y - self.lo) / self.width)
        k = np.where(k >= 0, k, 0)  # before the corridor, and NaN
        return np.minimum(k, self.sections - 1).astype(np.int64)

    def owned(self, k: int):
        """Section k's owned range [from, to)."""
        return (self.lo + k * self.width,
                self.hi if k == self.sections - 1 else self.lo + (k + 1) * self.width)

    def in_span(self, k: int, y) -> np.ndarray:
        """Whether each position of `y` is within section k's span (ends included); the first
        and the last span reach past the corridor's ends, as owner() does."""
        y = np.asarray(y, dtype=np.float64)
        lo, hi = self.owned(k)
        lo = -math.inf if k == 0 else lo - self.halo_m
        hi = math.inf if k == self.sections - 1 else hi + self.halo_m
        return (y >= lo) & (y <= hi)


def listed_targets(target: str) -> List[str]:
    """The replicas of a list target, each a target of its own: "ipv4:A:P,B:Q" gives
    ["ipv4:A:P", "ipv4:B:Q"] (ipv6: alike), "A:P,B:Q" gives ["A:P", "B:Q"]; any other target
    (one address, a URI such as dns:///name:port) is returned alone."""
    scheme = ""
    if target.startswith(("ipv4:", "ipv6:")):
        scheme, target = target[:5], target[5:]
    elif ":/" in target or "," not in target:
        return [target]
    return [scheme + a for a in target.split(",") if a]


class SectionedClient:
    """One Client per section of `plan` (see the module's docstring for the targets). seed:
    the shuffle of a list target (None: random); client_options: Client's (token, tls, wire,
    model, ...; not lb_policy: each section's channel goes to one address)."""

    def __init__(self, target: str, plan: SectionPlan, seed: Optional[int] = None,
                 **client_options):
        addresses = listed_targets(target)
        random.Random(seed).shuffle(addresses)
        self.plan = plan
        self.targets = [addresses[k % len(addresses)] for k in range(plan.sections)]
        self.clients = []
        try:
            for t in self.targets:
                self.clients.append(Client(t, **client_options))
        except Exception:
            self.close()
            raise

    def close(self):
        for c in self.clients:
            c.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def stream(self, frames: Iterable[Frame], model: Optional[str] = None,
               fallback_model: str = "", timeout: Optional[float] = None
               ) -> Iterator[FrameResult]:
        """Client.stream over the sections: every frame goes to every section (the vehicles of
        its span; possibly none), and one FrameResult per frame any section answered is
        yielded, in frame order, once every section has answered it or a later frame.
        predictions and incomplete: each vehicle from the section owning it in that frame (a
        frame a section skipped lacks that section's vehicles); skipped_frames: the most any
        section skipped before it, skipped_frame_ids their union; tracked_vehicles: the sum
        over the sections (a halo's vehicles count in each section tracking them); error: the
        first section's error for the frame. A section's stream failing raises its error."""
        plan, n = self.plan, self.plan.sections
        inputs = [queue.Queue() for _ in range(n)]
        results = queue.Queue()
        owners = {}  # frame id -> {vehicle id: owning section}
        owners_lock = threading.Lock()
        stop = threading.Event()

        def feed():
            try:
                for i, frame in enumerate(frames):
                    if stop.is_set():
                        break
                    try:
                        frame_id, time_us, vehicles = frame
                        rows = _vehicle_rows(vehicles)
                    except (TypeError, ValueError) as e:
                        raise ValueError(f"frames[{i}]: expected (frame_id, time_us, [(id, lane, "
                                         f"x, y), ...]): {e}") from None
                    y = rows[:, 3]
                    with owners_lock:
                        owners[int(frame_id)] = dict(zip(rows[:, 0].astype(np.int64).tolist(),
                                                         plan.owner(y).tolist()))
                    for k in range(n):
                        inputs[k].put((frame_id, time_us, rows[plan.in_span(k, y)]))
            except Exception as e:  # the caller's frames raised: the merged stream raises it
                results.put((None, e))
            finally:
                for q in inputs:
                    q.put(_END)

        def section_frames(k):
            while True:
                item = inputs[k].get()
                if item is _END:
                    return
                yield item

        def read(k):
            try:
                for r in self.clients[k].stream(section_frames(k), model=model,
                                                fallback_model=fallback_model, timeout=timeout):
                    results.put((k, r))
                results.put((k, _END))
            except Exception as e:
                results.put((k, e))

        threads = [threading.Thread(target=feed, daemon=True)]
        threads += [threading.Thread(target=read, args=(k,), daemon=True) for k in range(n)]
        for t in threads:
            t.start()
        newest = [-math.inf] * n  # per section, the newest frame answered (inf: ended)
        pending = {}  # frame id -> {section: FrameResult}
        try:
            while min(newest) < math.inf:
                k, item = results.get()
                if isinstance(item, Exception):
                    raise item
                if item is _END:
                    newest[k] = math.inf
                else:
                    pending.setdefault(item.frame_id, {})[k] = item
                    newest[k] = item.frame_id
                upto = min(newest)
                for f in sorted(f for f in pending if f <= upto):
                    with owners_lock:
                        own = owners.pop(f, {})
                    yield _merge(f, pending.pop(f), own)
        finally:
            stop.set()
            for q in inputs:
                q.put(_END)


def _merge(frame_id, parts, own):
    """One FrameResult of the sections' results `parts` {section: FrameResult} for one frame,
    each vehicle from its owner in `own`."""
    predictions, incomplete = {}, {}
    for k, r in parts.items():
        predictions.update((v, p) for v, p in r.predictions.items() if own.get(v) == k)
        incomplete.update((v, why) for v, why in r.incomplete.items() if own.get(v) == k)
    ordered = [parts[k] for k in sorted(parts)]
    skipped = sorted({f for r in ordered for f in r.skipped_frame_ids})
    return FrameResult(
        frame_id=frame_id, time_us=ordered[0].time_us, predictions=predictions,
        incomplete=incomplete, model=next((r.model for r in ordered if r.model), None),
        skipped_frames=max(r.skipped_frames for r in ordered),
        skipped_frame_ids=tuple(skipped),
        tracked_vehicles=sum(r.tracked_vehicles for r in ordered),
        error=next((r.error for r in ordered if r.error is not None), None))
