#include "client/replay_offline.h"

#include <vector>

#include "model/core/scene_layout.h"
#include "model/dataset/dataset.h"

namespace trajpred::client {

absl::StatusOr<HorizonRmse> OfflineRmse(const Recording& recording, const FrameIndex& frames,
                                        FrameRange range, const Predictor& predictor) {
  std::vector<Ego> egos;
  egos.reserve(recording.tracks.size());
  for (const Track& t : recording.tracks) egos.push_back(Ego{&t, -1});
  PieceOptions options;
  options.egos = EgoMode::kEveryVehicle;
  options.first_frame = range.first;
  options.last_frame = range.last;
  options.lanes.clear();
  for (const TrackRow& row : recording.rows) options.lanes.insert(row.lane);
  Dataset pieces;
  PieceStats stats;
  ExtractPieces(recording, frames, egos, options, 0, 0, &pieces, &stats, nullptr);
  std::vector<float> futures(pieces.size() * kFutureFloats);
  if (absl::Status s = predictor.Predict(pieces.scenes, absl::MakeSpan(futures)); !s.ok()) return s;
  HorizonRmse rmse;
  for (size_t i = 0; i < pieces.size(); ++i) {
    rmse.AddPiece(futures.data() + i * kFutureFloats, pieces.future(i));
  }
  return rmse;
}

}  // namespace trajpred::client
