// The predictions file `trajpred-client replay --out FILE` writes and `trajpred-client score`
// reads: one row per predicted vehicle, in the order the results arrived. Columns:
//   frame, time_us            the frame the prediction was made at (its current time t)
//   vehicle                   the vehicle id
//   model, version            the registry name and the SHA-256 of the weights that answered
//   fallback                  true when answered by the stream's fallback model
//   x1, y1, …, x10, y10       the future in metres in the replayed road frame, point k at
//                             t + 0.5·k s
//   neighbour0 … neighbour8   the neighbours in slot order (neighbour4 is the vehicle, -1 empty)
//   slot_mask                 the slots the answer read (VehiclePrediction.slot_mask, decimal:
//                             511 every slot, 16 the vehicle alone)
// CSV (RFC 4180, a header line) or JSON Lines (one object per line, "future": [[x, y] × 10] and
// "neighbours": [9 ids] instead of the numbered columns). Numbers are written in the shortest
// form that reads back to the same double, so a score from the file equals the replay's own.
#ifndef TRAJPRED_CLIENT_REPLAY_PREDICTIONS_H_
#define TRAJPRED_CLIENT_REPLAY_PREDICTIONS_H_

#include <array>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "trajpred/v1/stream.pb.h"

namespace trajpred::client {

enum class PredictionsFormat { kCsv, kJsonLines };

// `format` is "csv", "jsonl" or "" (then from the extension of `path`: .csv or .jsonl). Errors
// name --out_format or --out.
absl::StatusOr<PredictionsFormat> ChoosePredictionsFormat(const std::string& path,
                                                          const std::string& format);

struct PredictionRow {
  int64_t frame = 0;
  int64_t time_us = 0;
  int64_t vehicle = 0;
  std::string model;
  std::string version;
  bool fallback = false;
  std::array<double, 20> future = {};  // x1, y1, …, x10, y10
  std::array<int64_t, 9> neighbours = {};
  uint32_t slot_mask = 0;
};

class PredictionsWriter {
 public:
  // Creates (or truncates) `path`; the error names --out.
  static absl::StatusOr<std::unique_ptr<PredictionsWriter>> Open(const std::string& path,
                                                                 PredictionsFormat format);
  ~PredictionsWriter();

  // Appends a row per prediction of `result` (none for a frame error). A prediction without 10
  // points or 9 neighbour ids is an error naming the frame and the vehicle.
  absl::Status Add(const trajpred::v1::FrameResult& result);
  // Flushes and closes; reports any failed write. Rows written so far stay in the file either way.
  absl::Status Close();

  int64_t rows() const { return rows_; }

 private:
  PredictionsWriter(std::string path, std::FILE* file, PredictionsFormat format)
      : path_(std::move(path)), file_(file), format_(format) {}

  std::string path_;
  std::FILE* file_;
  PredictionsFormat format_;
  int64_t rows_ = 0;
};

// Every row of a file PredictionsWriter wrote, CSV or JSON Lines (told apart by the first byte:
// '{' is JSON Lines). Errors name the file, the line and the column.
absl::StatusOr<std::vector<PredictionRow>> ReadPredictions(const std::string& path);

}  // namespace trajpred::client

#endif  // TRAJPRED_CLIENT_REPLAY_PREDICTIONS_H_
