#include "model/training/vehicle_folds.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <tuple>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "util/random.h"

namespace trajpred {
namespace {

using EgoKey = std::tuple<uint32_t, int32_t, int32_t>;

EgoKey KeyOf(const PieceInfo& p) { return {p.source, p.period, p.vehicle_id}; }

// The egos of `indices` with their piece counts, in a seeded random order.
std::vector<std::pair<EgoKey, size_t>> ShuffledEgos(const Dataset& data,
                                                    const std::vector<size_t>& indices,
                                                    uint64_t seed) {
  std::map<EgoKey, size_t> count;  // ordered, so the shuffle starts from a fixed order
  for (size_t i : indices) ++count[KeyOf(data.pieces[i])];
  std::vector<std::pair<EgoKey, size_t>> egos(count.begin(), count.end());
  std::mt19937_64 rng(seed);
  Shuffle(egos, rng);
  return egos;
}

}  // namespace

absl::StatusOr<std::vector<int>> VehicleFolds(const Dataset& data,
                                              const std::vector<size_t>& indices, int folds,
                                              uint64_t seed) {
  if (folds < 2) return absl::InvalidArgumentError(absl::StrCat("folds must be ≥ 2, got ", folds));
  const std::vector<std::pair<EgoKey, size_t>> egos = ShuffledEgos(data, indices, seed);
  if (egos.size() < static_cast<size_t>(folds)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "folds: ", folds, " folds need at least as many egos, the pieces have ", egos.size()));
  }
  std::vector<size_t> size(folds, 0);
  std::map<EgoKey, int> fold_of;
  for (const auto& [key, pieces] : egos) {
    const int f = static_cast<int>(std::min_element(size.begin(), size.end()) - size.begin());
    size[f] += pieces;
    fold_of[key] = f;
  }
  std::vector<int> out;
  out.reserve(indices.size());
  for (size_t i : indices) out.push_back(fold_of.at(KeyOf(data.pieces[i])));
  return out;
}

absl::StatusOr<VehicleHoldOut> HoldOutVehicles(const Dataset& data,
                                               const std::vector<size_t>& indices, double fraction,
                                               uint64_t seed) {
  if (!(fraction > 0 && fraction < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("validation fraction must be in (0, 1), got ", fraction));
  }
  const size_t target =
      static_cast<size_t>(std::llround(fraction * static_cast<double>(indices.size())));
  std::map<EgoKey, bool> held;
  size_t in_held = 0;
  for (const auto& [key, pieces] : ShuffledEgos(data, indices, seed)) {
    const bool take = in_held < target;
    held[key] = take;
    if (take) in_held += pieces;
  }
  VehicleHoldOut out;
  for (size_t i : indices) (held.at(KeyOf(data.pieces[i])) ? out.held_out : out.kept).push_back(i);
  if (out.kept.empty() || out.held_out.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("validation fraction ", fraction, " of ",
                                                   indices.size(), " pieces from ", held.size(),
                                                   " egos leaves one side empty"));
  }
  return out;
}

}  // namespace trajpred
