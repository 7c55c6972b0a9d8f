// RMSE at 1–5 s (future points 2, 4, …, 10) of predictions against a recording's own future.
// `replay` adds each prediction as it streams in and `score` each row of a saved predictions file
// through the same Add, so both print the same table for the same predictions.
#ifndef TRAJPRED_CLIENT_REPLAY_RMSE_H_
#define TRAJPRED_CLIENT_REPLAY_RMSE_H_

#include <cstdint>
#include <string>

#include "absl/strings/string_view.h"
#include "absl/types/span.h"
#include "model/tracks/ngsim_reader.h"

namespace trajpred::client {

// The header of the table HorizonRmse::Row fills, with the line introducing it.
extern const char kRmseTableHeader[];

class HorizonRmse {
 public:
  // A prediction made at `frame` for `vehicle`: 20 values x1, y1, …, x10, y10 in metres in the
  // recording's road frame, point k at t + 0.5·k s. Counted only when the recording holds the
  // vehicle at frame + 5 s (and `xy` has 20 values); returns whether it was counted.
  bool Add(const Recording& rec, int64_t vehicle, int64_t frame, absl::Span<const double> xy);
  // A dataset piece's predicted future against its truth, both ego-centred feet (kFutureFloats).
  void AddPiece(const float* future, const float* truth);

  int64_t n() const { return n_; }
  // "| who | n | rmse 1 s | … | rmse 5 s |" (nan for n = 0), four decimals, no newline.
  std::string Row(absl::string_view who) const;

 private:
  int64_t n_ = 0;
  double sum_[5] = {};
};

}  // namespace trajpred::client

#endif  // TRAJPRED_CLIENT_REPLAY_RMSE_H_
