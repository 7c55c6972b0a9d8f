// The offline pipeline on the frames a replay streamed, for comparison with the stream's RMSE:
// the dataset builder's every-vehicle pieces of those frames, in every lane of the recording,
// through a predictor, against their recorded future. A piece is a vehicle with a complete
// neighbourhood and 3 s of history, as the stream's model answers, so on the same frames the
// stream's model row and this one count the same predictions.
#ifndef TRAJPRED_CLIENT_REPLAY_OFFLINE_H_
#define TRAJPRED_CLIENT_REPLAY_OFFLINE_H_

#include "absl/status/statusor.h"
#include "client/replay_input.h"
#include "client/replay_rmse.h"
#include "model/core/predictor.h"
#include "model/dataset/pieces.h"
#include "model/tracks/ngsim_reader.h"

namespace trajpred::client {

// `frames` indexes `recording`. Errors are the predictor's.
absl::StatusOr<HorizonRmse> OfflineRmse(const Recording& recording, const FrameIndex& frames,
                                        FrameRange range, const Predictor& predictor);

}  // namespace trajpred::client

#endif  // TRAJPRED_CLIENT_REPLAY_OFFLINE_H_
