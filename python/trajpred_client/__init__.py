"""trajpred_client: the Python client of the trajpred server (gRPC trajpred.v1).

    import numpy as np, trajpred_client
    with trajpred_client.Client("127.0.0.1:50051") as c:
        future = c.predict(scene)  # scene [9, 16, 2] metres -> [10, 2]
"""
from .client import (FUTURE_SHAPE, SCENE_SHAPE, BatchResult, Client, FrameResult, ModelInfo,
                     ModelRef, OutsideTrainedRangeWarning, RangeExcess, TlsConfig,
                     VehiclePrediction)
from .errors import (Cancelled, DeadlineExceeded, InvalidArgument, NotFound, ResourceExhausted,
                     TrajpredError, Unauthenticated, Unavailable)
from .sections import DEFAULT_HALO_M, SectionedClient, SectionPlan

__all__ = ["Client", "TlsConfig", "ModelRef", "ModelInfo", "BatchResult", "FrameResult",
           "VehiclePrediction", "RangeExcess", "OutsideTrainedRangeWarning", "SCENE_SHAPE",
           "FUTURE_SHAPE", "SectionPlan", "SectionedClient", "DEFAULT_HALO_M", "TrajpredError",
           "InvalidArgument", "NotFound", "Unavailable", "ResourceExhausted",
           "DeadlineExceeded", "Cancelled", "Unauthenticated"]
