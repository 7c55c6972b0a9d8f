#include "model/training/evaluation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/types/span.h"

namespace trajpred {

const char* PhaseName(Phase phase) {
  switch (phase) {
    case Phase::kBefore:
      return "before";
    case Phase::kDuring:
      return "during";
    case Phase::kAfter:
      return "after";
  }
  return "?";
}

std::optional<Phase> PhaseOf(const PieceInfo& piece) {
  if (piece.lane_change_frame < 0) return std::nullopt;
  const int c = piece.lane_change_frame, t = piece.frame;
  if (c > t + 50) return Phase::kBefore;
  if (c < t - 30) return Phase::kAfter;
  return Phase::kDuring;
}

Rmse RmseOf(const Dataset& data, const std::vector<size_t>& indices, const float* predicted) {
  Rmse r;
  r.pieces = static_cast<int64_t>(indices.size());
  std::array<double, kHorizons> sums = {};
  for (size_t k = 0; k < indices.size(); ++k) {
    const float* truth = data.future(indices[k]);
    const float* pred = predicted + k * kFutureFloats;
    for (int h = 0; h < kHorizons; ++h) {
      const double dx =
          pred[FutureIndex(kHorizonIndex[h], 0)] - truth[FutureIndex(kHorizonIndex[h], 0)];
      const double dy =
          pred[FutureIndex(kHorizonIndex[h], 1)] - truth[FutureIndex(kHorizonIndex[h], 1)];
      sums[h] += dx * dx + dy * dy;
    }
  }
  for (int h = 0; h < kHorizons; ++h) {
    r.metres[h] = indices.empty() ? std::numeric_limits<double>::quiet_NaN()
                                  : std::sqrt(sums[h] / indices.size()) * kMetresPerFoot;
  }
  return r;
}

std::vector<size_t> PiecesOf(const Dataset& data, Split split) {
  std::vector<size_t> out;
  for (size_t i = 0; i < data.size(); ++i) {
    if (data.pieces[i].split == split) out.push_back(i);
  }
  return out;
}

namespace {

absl::StatusOr<std::vector<float>> PredictPieces(const Predictor& predictor, const Dataset& data,
                                                 const std::vector<size_t>& indices,
                                                 absl::Span<const SlotMask> masks) {
  if (!masks.empty() && masks.size() != data.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat(masks.size(), " slot masks for a dataset of ", data.size(), " pieces"));
  }
  if (absl::Status s = CheckSlotMasks(masks, "piece"); !s.ok()) return s;
  std::vector<float> scenes(indices.size() * kSceneFloats);
  std::vector<SlotMask> scene_masks;
  for (size_t k = 0; k < indices.size(); ++k) {
    std::copy_n(data.scene(indices[k]), kSceneFloats, scenes.data() + k * kSceneFloats);
    if (!masks.empty()) scene_masks.push_back(masks[indices[k]]);
  }
  std::vector<float> predicted(indices.size() * kFutureFloats);
  if (absl::Status s = predictor.Predict(scenes, scene_masks, absl::MakeSpan(predicted)); !s.ok()) {
    return s;
  }
  return predicted;
}

}  // namespace

absl::StatusOr<Rmse> EvaluatePieces(const Predictor& predictor, const Dataset& data,
                                    const std::vector<size_t>& indices,
                                    absl::Span<const SlotMask> masks) {
  if (indices.empty()) return absl::InvalidArgumentError("no pieces to evaluate");
  absl::StatusOr<std::vector<float>> predicted = PredictPieces(predictor, data, indices, masks);
  if (!predicted.ok()) return predicted.status();
  return RmseOf(data, indices, predicted->data());
}

absl::StatusOr<Evaluation> EvaluateBreakdown(const Predictor& predictor, const Dataset& data,
                                             const std::vector<size_t>& indices,
                                             absl::Span<const SlotMask> masks) {
  if (indices.empty()) return absl::InvalidArgumentError("no pieces to evaluate");
  absl::StatusOr<std::vector<float>> prediction = PredictPieces(predictor, data, indices, masks);
  if (!prediction.ok()) return prediction.status();
  const std::vector<float>& predicted = *prediction;
  // The RMSE of the pieces for which group(piece) == g.
  auto rmse_where = [&](auto group, auto g) {
    std::vector<size_t> subset;
    std::vector<float> subset_pred;
    for (size_t k = 0; k < indices.size(); ++k) {
      if (group(data.pieces[indices[k]], k) != g) continue;
      subset.push_back(indices[k]);
      subset_pred.insert(subset_pred.end(), predicted.begin() + k * kFutureFloats,
                         predicted.begin() + (k + 1) * kFutureFloats);
    }
    return RmseOf(data, subset, subset_pred.data());
  };
  Evaluation e;
  e.all = RmseOf(data, indices, predicted.data());
  for (int ph = 0; ph < kPhases; ++ph) {
    e.by_phase[ph] = rmse_where(
        [](const PieceInfo& p, size_t) {
          const std::optional<Phase> phase = PhaseOf(p);
          return phase ? static_cast<int>(*phase) : -1;
        },
        ph);
  }
  // The masks the predictor was given, not the pieces' own: they are what it saw.
  auto present = [&](const PieceInfo&, size_t k) {
    return masks.empty() ? kSlots - 1 : PresentNeighbours(masks[indices[k]]);
  };
  for (int n = 0; n < kSlots; ++n) e.by_neighbours[n] = rmse_where(present, n);
  std::set<int32_t> lanes;
  for (size_t i : indices) {
    if (data.pieces[i].lane != 0) lanes.insert(data.pieces[i].lane);
  }
  for (int32_t lane : lanes) {
    e.by_lane[lane] = rmse_where([](const PieceInfo& p, size_t) { return p.lane; }, lane);
  }
  return e;
}

absl::StatusOr<Evaluation> Evaluate(const Predictor& predictor, const Dataset& data, Split split,
                                    absl::Span<const SlotMask> masks) {
  const std::vector<size_t> indices = PiecesOf(data, split);
  if (indices.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "the dataset has no ", split == Split::kTest ? "test" : "training", " pieces"));
  }
  return EvaluateBreakdown(predictor, data, indices, masks);
}

Rmse PoolRmse(absl::Span<const Rmse> parts) {
  Rmse pooled;
  std::array<double, kHorizons> squares = {};
  for (const Rmse& part : parts) {
    if (part.pieces == 0) continue;
    pooled.pieces += part.pieces;
    for (int h = 0; h < kHorizons; ++h) {
      squares[h] += part.metres[h] * part.metres[h] * static_cast<double>(part.pieces);
    }
  }
  for (int h = 0; h < kHorizons; ++h) {
    pooled.metres[h] = pooled.pieces == 0
                           ? std::numeric_limits<double>::quiet_NaN()
                           : std::sqrt(squares[h] / static_cast<double>(pooled.pieces));
  }
  return pooled;
}

}  // namespace trajpred
