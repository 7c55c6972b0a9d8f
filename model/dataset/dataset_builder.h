// `trajpred dataset` as a library: NGSIM and SUMO FCD files in, a split Dataset and a report of
// every count out (what was read and rejected, the ego funnel, why candidates were dropped, how
// often the geometric and NGSIM-column neighbours disagree).
#ifndef TRAJPRED_MODEL_DATASET_DATASET_BUILDER_H_
#define TRAJPRED_MODEL_DATASET_DATASET_BUILDER_H_

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "model/dataset/dataset.h"
#include "model/dataset/ego_selection.h"
#include "model/dataset/pieces.h"
#include "model/dataset/split.h"
#include "model/tracks/track.h"
#include "model/tracks/track_file.h"

namespace trajpred {

struct DatasetBuildOptions {
  TrackReadOptions read;
  EgoCriteria egos;     // lane-change mode
  PieceOptions pieces;  // its `lanes` is set from egos.lanes
  SplitMode split = SplitMode::kRandom;
  uint64_t seed = 1;
  double test_fraction = 0.3;
};

struct EgoSummary {
  int32_t period = 0;
  int32_t vehicle_id = 0;
  int32_t lane_change_frame = -1;
  int64_t pieces = 0;
};

struct SourceSummary {
  std::string path;  // as recorded (model/dataset/provenance.h), not as given
  std::string sha256;
  TrackReadReport read;
  int periods = 0;
  Funnel funnel;                 // lane-change mode
  std::vector<EgoSummary> egos;  // selected egos (every vehicle in the every-vehicle mode)
  PieceStats pieces;
};

struct DatasetBuildReport {
  std::vector<SourceSummary> sources;
  Funnel funnel;
  PieceStats pieces;
  int64_t train = 0;
  int64_t test = 0;
  double read_seconds = 0;
  double extract_seconds = 0;
};

struct DatasetBuild {
  Dataset dataset;
  DatasetBuildReport report;
};

// `options` is recorded in dataset.options. `progress` (may be empty) receives one-line
// messages as files are read and pieces extracted. SUMO input has no Preceding/Following
// columns, so it refuses NeighbourMode::kColumns; min_neighbours outside 0–8 is InvalidArgument.
absl::StatusOr<DatasetBuild> BuildDataset(const std::vector<TrackInput>& inputs,
                                          const DatasetBuildOptions& options,
                                          const std::function<void(absl::string_view)>& progress);

// "1-4" or "1,2,5" or a mix ("1-3,5"): positive integers.
absl::StatusOr<std::set<int32_t>> ParseIntSet(absl::string_view text);
std::string FormatIntSet(const std::set<int32_t>& values);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_DATASET_DATASET_BUILDER_H_
