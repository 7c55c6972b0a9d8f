#include "model/training/time_blocked_folds.h"

#include <algorithm>
#include <map>
#include <set>
#include <tuple>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace trajpred {
namespace {

using Timeline = std::pair<uint32_t, int32_t>;  // source, period
using VehicleKey = std::tuple<uint32_t, int32_t, int32_t>;

Timeline TimelineOf(const PieceInfo& p) { return {p.source, p.period}; }

}  // namespace

absl::StatusOr<std::vector<TimeBlockedFold>> TimeBlockedFolds(const Dataset& data,
                                                              const std::vector<size_t>& indices,
                                                              const TimeBlockOptions& o) {
  if (o.folds < 2) {
    return absl::InvalidArgumentError(absl::StrCat("folds must be ≥ 2, got ", o.folds));
  }
  if (o.history_frames < 0 || o.future_frames < 0 || o.gap_frames < 0) {
    return absl::InvalidArgumentError("time blocks: window and gap frames must be ≥ 0");
  }
  // Each timeline's pieces by current frame; the block of a piece is that of the first piece of
  // its frame by rank, so blocks are contiguous in time and balanced in pieces.
  std::map<Timeline, std::vector<std::pair<int32_t, size_t>>> by_timeline;  // frame, position
  for (size_t k = 0; k < indices.size(); ++k) {
    const PieceInfo& p = data.pieces[indices[k]];
    by_timeline[TimelineOf(p)].push_back({p.frame, k});
  }
  std::vector<int> block(indices.size());
  // Per fold and timeline: the first and last current frame of the block.
  std::vector<std::map<Timeline, std::pair<int32_t, int32_t>>> span(o.folds);
  for (auto& [timeline, pieces] : by_timeline) {
    std::sort(pieces.begin(), pieces.end());
    const size_t n = pieces.size();
    size_t first_of_frame = 0;
    for (size_t r = 0; r < n; ++r) {
      if (r > 0 && pieces[r].first != pieces[r - 1].first) first_of_frame = r;
      const int b = static_cast<int>(first_of_frame * static_cast<size_t>(o.folds) / n);
      block[pieces[r].second] = b;
      auto [it, inserted] =
          span[b].emplace(timeline, std::make_pair(pieces[r].first, pieces[r].first));
      if (!inserted) it->second.second = pieces[r].first;
    }
  }
  std::vector<TimeBlockedFold> folds(o.folds);
  for (int f = 0; f < o.folds; ++f) {
    TimeBlockedFold& fold = folds[f];
    std::set<VehicleKey> test_egos;
    for (size_t k = 0; k < indices.size(); ++k) {
      if (block[k] != f) continue;
      const PieceInfo& p = data.pieces[indices[k]];
      fold.test.push_back(indices[k]);
      test_egos.insert({p.source, p.period, p.vehicle_id});
    }
    if (fold.test.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("time blocks: block ", f + 1, " of ", o.folds,
                       " holds no piece (fewer distinct current frames than folds)"));
    }
    for (size_t k = 0; k < indices.size(); ++k) {
      if (block[k] == f) continue;
      const PieceInfo& p = data.pieces[indices[k]];
      if (auto it = span[f].find(TimelineOf(p)); it != span[f].end()) {
        // The test windows cover frames first − history … last + future.
        const int64_t test_begin = int64_t{it->second.first} - o.history_frames;
        const int64_t test_end = int64_t{it->second.second} + o.future_frames;
        const int64_t begin = int64_t{p.frame} - o.history_frames;
        const int64_t end = int64_t{p.frame} + o.future_frames;
        if (!(end + o.gap_frames <= test_begin || begin >= test_end + o.gap_frames)) {
          ++fold.dropped_by_gap;
          continue;
        }
      }
      bool seen = test_egos.count({p.source, p.period, p.vehicle_id}) > 0;
      for (int s = 0; s < kSlots && !seen; ++s) {
        seen = p.neighbour_ids[s] != kNoNeighbourId &&
               test_egos.count({p.source, p.period, p.neighbour_ids[s]}) > 0;
      }
      if (seen) {
        ++fold.dropped_by_vehicle;
        continue;
      }
      fold.train.push_back(indices[k]);
    }
  }
  return folds;
}

}  // namespace trajpred
