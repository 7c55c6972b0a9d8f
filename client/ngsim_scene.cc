#include "client/ngsim_scene.h"

#include "absl/strings/str_cat.h"
#include "model/dataset/dataset.h"
#include "model/dataset/ego_selection.h"
#include "model/dataset/pieces.h"
#include "model/tracks/ngsim_reader.h"
#include "model/weights/safetensors.h"
#include "util/file_io.h"

namespace trajpred::client {

absl::StatusOr<NgsimScene> SceneFromNgsim(const std::string& path, int32_t vehicle_id,
                                          int32_t frame, int period) {
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  if (!bytes.ok()) return bytes.status();
  absl::StatusOr<TrackFile> file = ParseNgsim(path, *bytes, NgsimReadOptions());
  if (!file.ok()) return file.status();
  for (int p = 0; p < static_cast<int>(file->recordings.size()); ++p) {
    if (period >= 0 && p != period) continue;
    const Recording& recording = file->recordings[p];
    const Track* track = recording.FindTrack(vehicle_id);
    if (track == nullptr) continue;
    if (!track->has_frame(frame)) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": vehicle ", vehicle_id,
                                                     " is in frames ", track->first_frame, "-",
                                                     track->last_frame(), ", not ", frame));
    }
    FrameIndex frames(recording);
    PieceOptions options;
    options.egos = EgoMode::kEveryVehicle;
    options.first_frame = frame;
    options.last_frame = frame;
    options.lanes = {1, 2, 3, 4, 5, 6, 7, 8};
    const Ego ego{track, -1};
    Dataset dataset;
    PieceStats stats;
    ExtractPieces(recording, frames, absl::MakeConstSpan(&ego, 1), options, 0, p, &dataset, &stats,
                  nullptr);
    if (dataset.size() != 1) {
      const char* why = stats.ego_history_short         ? "its 3 s history is incomplete"
                        : stats.ego_future_short        ? "its 5 s future is not in the file"
                        : stats.neighbour_missing       ? "one of its eight neighbours is missing"
                        : stats.neighbour_history_short ? "a neighbour's 3 s history is incomplete"
                                                        : "the frame is outside the usable range";
      return absl::InvalidArgumentError(absl::StrCat(path, ": no scene for vehicle ", vehicle_id,
                                                     " at frame ", frame, ": ", why));
    }
    // Back from the pipeline's ego-centred feet to NGSIM's road frame, in metres.
    const TrackRow& now = recording.row(*track, frame);
    NgsimScene out;
    out.period = p;
    for (int s = 0; s < kSlots; ++s) {
      out.vehicle_ids[s] = dataset.pieces[0].neighbour_ids[s];
      trajpred::v1::Track* t = out.scene.add_tracks();
      for (int k = 0; k < kHistoryPoints; ++k) {
        trajpred::v1::Point* q = t->add_points();
        q->set_x((now.x + dataset.scene(0)[SceneIndex(s, k, 0)]) * kMetresPerFoot);
        q->set_y((now.y + dataset.scene(0)[SceneIndex(s, k, 1)]) * kMetresPerFoot);
      }
    }
    for (int k = 0; k < kFuturePoints; ++k) {
      trajpred::v1::Point* q = out.truth.add_points();
      q->set_x((now.x + dataset.future(0)[FutureIndex(k, 0)]) * kMetresPerFoot);
      q->set_y((now.y + dataset.future(0)[FutureIndex(k, 1)]) * kMetresPerFoot);
    }
    return out;
  }
  return absl::NotFoundError(absl::StrCat(path, ": no vehicle ", vehicle_id,
                                          period >= 0 ? absl::StrCat(" in period ", period) : ""));
}

}  // namespace trajpred::client
