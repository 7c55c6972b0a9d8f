#include "model/training/trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <numeric>
#include <optional>
#include <random>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "model/core/predictor.h"
#include "model/training/adam.h"
#include "model/training/augmentation.h"
#include "model/training/evaluation.h"
#include "model/training/layer_groups.h"
#include "model/training/model_gradients.h"
#include "model/training/param_tensors.h"
#include "model/training/vehicle_folds.h"
#include "model/weights/sha256.h"

namespace trajpred {
namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

bool HasEmptySlot(absl::Span<const SlotMask> masks) {
  return std::any_of(masks.begin(), masks.end(), [](SlotMask m) { return m != kAllSlots; });
}

// The options a checkpoint must have been written with to be resumed by this run.
// Options that are off do not enter, so checkpoints of runs without them stay resumable.
std::map<std::string, std::string> RunKeys(const Dataset& data, absl::Span<const SlotMask> masks,
                                           const TrainOptions& o) {
  std::map<std::string, std::string> keys = {
      {"architecture", std::string(ArchitectureName(o.arch))},
      {"seed", absl::StrCat(o.seed)},
      {"batch", absl::StrCat(o.batch)},
      {"lr", absl::StrFormat("%.17g", o.lr)},
      {"dataset_sha256", DatasetChecksum(data)}};
  if (o.validation_fraction != 0) {
    keys["validation_fraction"] = absl::StrFormat("%.17g", o.validation_fraction);
  }
  if (o.early_stopping != 0) keys["early_stopping"] = absl::StrCat(o.early_stopping);
  if (o.weight_decay != 0) keys["weight_decay"] = absl::StrFormat("%.17g", o.weight_decay);
  if (o.mirror) keys.emplace("mirror", "true");
  if (o.neighbour_noise_ft != 0) {
    keys["neighbour_noise_ft"] = absl::StrFormat("%.17g", o.neighbour_noise_ft);
  }
  if (!o.init_sha256.empty()) keys["init_sha256"] = o.init_sha256;
  if (o.output_base != OutputBase::kOrigin) {
    keys["output_base"] = std::string(OutputBaseName(o.output_base));
  }
  if (!o.lr_scale.empty()) {
    keys["lr_scale"] = absl::StrJoin(o.lr_scale, ",", [](std::string* out, const auto& g) {
      absl::StrAppendFormat(out, "%s=%.17g", g.first, g.second);
    });
  }
  if (!o.mix_weights.empty()) {
    keys["mix_weights"] = absl::StrJoin(o.mix_weights, ",", [](std::string* out, double w) {
      absl::StrAppendFormat(out, "%.17g", w);
    });
    keys["mix_input_sha256"] = Sha256Hex(absl::string_view(
        reinterpret_cast<const char*>(o.mix_input.data()), o.mix_input.size() * sizeof(uint32_t)));
  }
  if (HasEmptySlot(masks)) {
    keys["slot_masks_sha256"] = Sha256Hex(absl::string_view(
        reinterpret_cast<const char*>(masks.data()), masks.size() * sizeof(SlotMask)));
  }
  return keys;
}

// The generator of one epoch's augmentations: its own stream, apart from the shuffle's.
std::mt19937_64 AugmentationRng(uint64_t seed, int epoch) {
  std::seed_seq seq{static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32),
                    static_cast<uint32_t>(epoch), 0x61756755u};
  return std::mt19937_64(seq);
}

absl::Status CheckOptions(const TrainOptions& o) {
  if (o.epochs < (o.init ? 0 : 1)) {
    return absl::InvalidArgumentError(
        "epochs must be at least 1 (0 only with starting weights, which are then kept)");
  }
  if (o.batch < 1) return absl::InvalidArgumentError("batch must be at least 1");
  if (!(o.lr > 0) || !std::isfinite(o.lr)) {
    return absl::InvalidArgumentError("learning rate must be positive");
  }
  if (!(o.validation_fraction >= 0 && o.validation_fraction < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("validation fraction must be in [0, 1), got ", o.validation_fraction));
  }
  if (o.early_stopping < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("early stopping patience must be ≥ 0, got ", o.early_stopping));
  }
  if (o.early_stopping > 0 && o.validation_fraction == 0) {
    return absl::InvalidArgumentError("early stopping needs a validation fraction above 0");
  }
  if (!(o.weight_decay >= 0) || !std::isfinite(o.weight_decay) || o.lr * o.weight_decay >= 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("weight decay must be ≥ 0 with lr × weight decay < 1, got ", o.weight_decay));
  }
  if (!(o.neighbour_noise_ft >= 0) || !std::isfinite(o.neighbour_noise_ft)) {
    return absl::InvalidArgumentError(
        absl::StrCat("neighbour noise must be ≥ 0 feet, got ", o.neighbour_noise_ft));
  }
  if (o.init && o.init->base != o.output_base) {
    return absl::InvalidArgumentError(absl::StrCat("the starting weights' outputs are relative to ",
                                                   OutputBaseName(o.init->base), ", this run's to ",
                                                   OutputBaseName(o.output_base)));
  }
  if (o.init && o.init->arch != o.arch) {
    return absl::InvalidArgumentError(
        absl::StrCat("the initial weights are ", ArchitectureName(o.init->arch),
                     ", the architecture trained is ", ArchitectureName(o.arch)));
  }
  if (!o.mix_weights.empty()) {
    double sum = 0;
    for (double w : o.mix_weights) {
      if (!(w >= 0) || !std::isfinite(w)) {
        return absl::InvalidArgumentError(absl::StrCat("mix weights must be ≥ 0, got ", w));
      }
      sum += w;
    }
    if (!(sum > 0)) return absl::InvalidArgumentError("mix weights must not all be 0");
  }
  return absl::OkStatus();
}

// Fisher–Yates with a plain modulo: the same permutation with every standard library.
std::vector<size_t> Permutation(size_t count, std::seed_seq& seq) {
  std::mt19937_64 rng(seq);
  std::vector<size_t> order(count);
  std::iota(order.begin(), order.end(), size_t{0});
  for (size_t i = count; i > 1; --i) std::swap(order[i - 1], order[rng() % i]);
  return order;
}

absl::Status CheckData(const Dataset& data, absl::Span<const SlotMask> masks) {
  if (data.scenes.size() != data.size() * kSceneFloats ||
      data.futures.size() != data.size() * kFutureFloats) {
    return absl::InvalidArgumentError("dataset: scene/future arrays do not match the piece count");
  }
  if (!masks.empty() && masks.size() != data.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat(masks.size(), " slot masks for a dataset of ", data.size(), " pieces"));
  }
  if (absl::Status s = CheckSlotMasks(masks, "piece"); !s.ok()) return s;
  for (size_t i = 0; i < data.scenes.size(); ++i) {
    if (!std::isfinite(data.scenes[i])) {
      return absl::InvalidArgumentError(
          absl::StrCat("dataset: piece ", i / kSceneFloats, " has a non-finite history value"));
    }
  }
  for (size_t i = 0; i < data.futures.size(); ++i) {
    if (!std::isfinite(data.futures[i])) {
      return absl::InvalidArgumentError(
          absl::StrCat("dataset: piece ", i / kFutureFloats, " has a non-finite future value"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

double ValidationScore(const std::array<double, kHorizons>& rmse) {
  double sum = 0;
  for (double v : rmse) sum += v;
  return sum / kHorizons;
}

std::string DatasetChecksum(const Dataset& data) {
  std::string bytes(reinterpret_cast<const char*>(data.scenes.data()),
                    data.scenes.size() * sizeof(float));
  bytes.append(reinterpret_cast<const char*>(data.futures.data()),
               data.futures.size() * sizeof(float));
  for (const PieceInfo& p : data.pieces) bytes.push_back(static_cast<char>(p.split));
  return Sha256Hex(bytes);
}

std::vector<size_t> EpochOrder(size_t count, uint64_t seed, int epoch) {
  std::seed_seq seq{static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32),
                    static_cast<uint32_t>(epoch)};
  return Permutation(count, seq);
}

std::vector<size_t> MixedEpochOrder(const std::vector<uint32_t>& input_of,
                                    const std::vector<double>& weights, uint64_t seed, int epoch) {
  const size_t count = input_of.size();
  std::vector<std::vector<size_t>> members(weights.size());
  for (size_t i = 0; i < count; ++i) members[input_of[i]].push_back(i);
  double total = 0;
  for (double w : weights) total += w;
  std::vector<size_t> share(weights.size(), 0);
  std::vector<std::pair<double, size_t>> remainders;  // of the inputs with a positive weight
  size_t given = 0;
  for (size_t k = 0; k < weights.size(); ++k) {
    if (weights[k] <= 0) continue;
    const double exact = weights[k] / total * static_cast<double>(count);
    share[k] = static_cast<size_t>(std::floor(exact));
    given += share[k];
    remainders.push_back({exact - std::floor(exact), k});
  }
  std::stable_sort(remainders.begin(), remainders.end(),
                   [](const auto& a, const auto& b) { return a.first > b.first; });
  for (size_t j = 0; given < count && !remainders.empty(); ++j, ++given) {
    ++share[remainders[j % remainders.size()].second];
  }
  std::vector<size_t> drawn;
  drawn.reserve(count);
  for (size_t k = 0; k < weights.size(); ++k) {
    for (uint32_t round = 0; share[k] > 0 && !members[k].empty(); ++round) {
      std::seed_seq seq{static_cast<uint32_t>(seed),
                        static_cast<uint32_t>(seed >> 32),
                        static_cast<uint32_t>(epoch),
                        static_cast<uint32_t>(k),
                        round,
                        0x6d697875u};
      for (size_t j : Permutation(members[k].size(), seq)) {
        if (share[k] == 0) break;
        drawn.push_back(members[k][j]);
        --share[k];
      }
    }
  }
  std::vector<size_t> order(drawn.size());
  const std::vector<size_t> shuffle = EpochOrder(drawn.size(), seed, epoch);
  for (size_t i = 0; i < drawn.size(); ++i) order[i] = drawn[shuffle[i]];
  return order;
}

absl::StatusOr<TrainResult> Train(const Dataset& data, const TrainOptions& o,
                                  const TrainCallbacks& callbacks) {
  return Train(data, {}, o, callbacks);
}

absl::StatusOr<TrainResult> Train(const Dataset& data, absl::Span<const SlotMask> masks,
                                  const TrainOptions& o, const TrainCallbacks& callbacks) {
  if (!TraitsOf(o.arch).has_weights) {
    return absl::InvalidArgumentError(
        absl::StrCat(ArchitectureName(o.arch), " has no weights to train"));
  }
  if (absl::Status s = CheckOptions(o); !s.ok()) return s;
  if (absl::Status s = CheckData(data, masks); !s.ok()) return s;
  TrainResult result;
  result.fit_pieces = PiecesOf(data, Split::kTrain);
  if (result.fit_pieces.empty()) {
    return absl::InvalidArgumentError("the dataset has no training pieces");
  }
  if (o.validation_fraction > 0) {
    absl::StatusOr<VehicleHoldOut> h =
        HoldOutVehicles(data, result.fit_pieces, o.validation_fraction, o.seed);
    if (!h.ok()) return h.status();
    result.fit_pieces = std::move(h->kept);
    result.validation_pieces = std::move(h->held_out);
  }
  const std::vector<size_t>& train = result.fit_pieces;
  std::vector<uint32_t> train_input;  // of the pieces of `train`, with mixing
  if (!o.mix_weights.empty()) {
    if (o.mix_input.size() != data.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat(o.mix_input.size(), " mix inputs for ", data.size(), " pieces"));
    }
    std::vector<size_t> per_input(o.mix_weights.size(), 0);
    for (size_t piece : train) {
      if (o.mix_input[piece] >= o.mix_weights.size()) {
        return absl::InvalidArgumentError(absl::StrCat("piece ", piece, " is of mix input ",
                                                       o.mix_input[piece], ", there are ",
                                                       o.mix_weights.size()));
      }
      train_input.push_back(o.mix_input[piece]);
      ++per_input[o.mix_input[piece]];
    }
    for (size_t k = 0; k < per_input.size(); ++k) {
      if (o.mix_weights[k] > 0 && per_input[k] == 0) {
        return absl::InvalidArgumentError(absl::StrCat("mix input ", k + 1, " has weight ",
                                                       o.mix_weights[k],
                                                       " but no training pieces to fit on"));
      }
    }
  }
  absl::StatusOr<std::vector<double>> lr_scale = TensorLrScales(o.arch, o.lr_scale);
  if (!lr_scale.ok()) return lr_scale.status();
  result.trained_with_empty_slots =
      !masks.empty() && std::any_of(train.begin(), train.end(),
                                    [&](size_t piece) { return masks[piece] != kAllSlots; });
  result.trained_range = MeasureTrainedRange(data.scenes.data(), train);

  result.params = o.init ? *o.init : InitParams(o.arch, o.seed);
  result.params.base = o.output_base;
  Adam adam(result.params, AdamOptions{.lr = o.lr, .weight_decay = o.weight_decay},
            *std::move(lr_scale));
  std::optional<ModelParams<float>> best;  // with early stopping
  const std::map<std::string, std::string> run = RunKeys(data, masks, o);
  if (!o.checkpoint_path.empty() && std::filesystem::exists(o.checkpoint_path)) {
    absl::StatusOr<Checkpoint> c = LoadCheckpoint(o.checkpoint_path, result.params);
    if (!c.ok()) return c.status();
    // Both ways: an option this run has that the checkpoint's lacks, or the other way round.
    std::map<std::string, std::string> keys = run;
    keys.insert(c->run.begin(), c->run.end());
    for (const auto& [key, unused] : keys) {
      auto ours = run.find(key);
      auto theirs = c->run.find(key);
      const std::string value = ours == run.end() ? "" : ours->second;
      const std::string checkpoint_value = theirs == c->run.end() ? "" : theirs->second;
      if (ours == run.end() || theirs == c->run.end() || value != checkpoint_value) {
        return absl::FailedPreconditionError(absl::StrCat(
            "checkpoint '", o.checkpoint_path, "' is of another run: its ", key, " is '",
            checkpoint_value, "', this run's is '", value, "' (delete it to start over)"));
      }
    }
    if (static_cast<int>(c->history.size()) > o.epochs) {
      return absl::FailedPreconditionError(
          absl::StrCat("checkpoint '", o.checkpoint_path, "' has ", c->history.size(),
                       " epochs done, more than the ", o.epochs, " asked for"));
    }
    result.params = std::move(c->params);
    adam.first_moment() = std::move(c->adam_m);
    adam.second_moment() = std::move(c->adam_v);
    adam.set_steps(c->adam_steps);
    result.history = std::move(c->history);
    result.resumed_epochs = static_cast<int>(result.history.size());
    best = std::move(c->best);
    if (o.early_stopping > 0 && !best && !result.history.empty()) {
      return absl::FailedPreconditionError(
          absl::StrCat("checkpoint '", o.checkpoint_path, "' holds no best weights"));
    }
    if (callbacks.on_epoch) {
      for (const EpochRecord& r : result.history) callbacks.on_epoch(r);
    }
  }

  const int64_t batches = (static_cast<int64_t>(train.size()) + o.batch - 1) / o.batch;
  const int64_t total_batches = batches * (o.epochs - result.resumed_epochs);
  TrainingWorkspace<float> ws;
  ModelParams<float> grads = ZerosLike(result.params);
  std::vector<float> scenes(static_cast<size_t>(o.batch) * kSceneFloats);
  std::vector<float> futures(static_cast<size_t>(o.batch) * kFutureFloats);
  std::vector<SlotMask> batch_masks(masks.empty() ? 0 : o.batch);
  // The best epoch so far (by validation score) and how many epochs have passed since.
  int best_epoch = 0;
  double best_score = std::numeric_limits<double>::infinity();
  for (const EpochRecord& r : result.history) {
    if (r.validation_rmse && ValidationScore(*r.validation_rmse) < best_score) {
      best_score = ValidationScore(*r.validation_rmse);
      best_epoch = r.epoch;
    }
  }
  auto stop_early = [&] {
    return o.early_stopping > 0 && best_epoch > 0 &&
           static_cast<int>(result.history.size()) - best_epoch >= o.early_stopping;
  };
  const Clock::time_point run_start = Clock::now();
  int64_t batches_done = 0;
  for (int epoch = result.resumed_epochs + 1; epoch <= o.epochs && !stop_early(); ++epoch) {
    const Clock::time_point epoch_start = Clock::now();
    const std::vector<size_t> order =
        o.mix_weights.empty() ? EpochOrder(train.size(), o.seed, epoch)
                              : MixedEpochOrder(train_input, o.mix_weights, o.seed, epoch);
    std::mt19937_64 augment = AugmentationRng(o.seed, epoch);
    double loss_sum = 0;
    for (int64_t b = 0; b < batches; ++b) {
      const size_t begin = static_cast<size_t>(b) * o.batch;
      const int n = static_cast<int>(std::min<size_t>(o.batch, train.size() - begin));
      for (int k = 0; k < n; ++k) {
        const size_t piece = train[order[begin + k]];
        float* scene = scenes.data() + k * kSceneFloats;
        float* future = futures.data() + k * kFutureFloats;
        std::copy_n(data.scene(piece), kSceneFloats, scene);
        std::copy_n(data.future(piece), kFutureFloats, future);
        if (!masks.empty()) batch_masks[k] = masks[piece];
        if (o.mirror && (augment() >> 63) != 0) {
          MirrorPiece(scene, future);
          if (!masks.empty()) batch_masks[k] = MirrorSlotMask(batch_masks[k]);
        }
        if (o.neighbour_noise_ft > 0) AddNeighbourNoise(scene, o.neighbour_noise_ft, augment);
      }
      if (o.output_base == OutputBase::kConstantVelocity) {
        ShiftByConstantVelocity(scenes.data(), n, -1, futures.data());
      }
      const float loss = LossAndGradients<float>(result.params, scenes.data(),
                                                 masks.empty() ? nullptr : batch_masks.data(),
                                                 futures.data(), n, ws, &grads);
      if (!std::isfinite(loss)) {
        return absl::InternalError(absl::StrCat("the loss became ", loss, " at epoch ", epoch,
                                                ", batch ", b + 1, " (try a smaller --lr)"));
      }
      adam.Step(result.params, grads);
      loss_sum += loss;
      ++batches_done;
      if (callbacks.on_batch) {
        const double elapsed = SecondsSince(run_start);
        callbacks.on_batch(TrainProgress{epoch, o.epochs, b + 1, batches,
                                         loss_sum / static_cast<double>(b + 1), elapsed,
                                         elapsed / static_cast<double>(batches_done) *
                                             static_cast<double>(total_batches - batches_done)});
      }
    }
    EpochRecord record;
    record.epoch = epoch;
    record.train_loss = loss_sum / static_cast<double>(batches);
    record.seconds = SecondsSince(epoch_start);
    if (o.validate && !PiecesOf(data, Split::kTest).empty()) {
      absl::StatusOr<Evaluation> e =
          Evaluate(*MakePredictor(result.params), data, Split::kTest, masks);
      if (!e.ok()) return e.status();
      record.test_rmse = e->all.metres;
    }
    if (!result.validation_pieces.empty()) {
      absl::StatusOr<Rmse> v =
          EvaluatePieces(*MakePredictor(result.params), data, result.validation_pieces, masks);
      if (!v.ok()) return v.status();
      record.validation_rmse = v->metres;
      if (ValidationScore(v->metres) < best_score) {
        best_score = ValidationScore(v->metres);
        best_epoch = epoch;
        if (o.early_stopping > 0) best = result.params;
      }
    }
    result.history.push_back(record);
    if (callbacks.on_epoch) callbacks.on_epoch(record);
    if (!o.checkpoint_path.empty()) {
      Checkpoint c{result.params,
                   adam.first_moment(),
                   adam.second_moment(),
                   adam.steps(),
                   result.history,
                   best,
                   run};
      if (absl::Status s = SaveCheckpoint(o.checkpoint_path, c); !s.ok()) return s;
    }
  }
  if (o.early_stopping > 0 && best) {
    result.params = *std::move(best);
    result.best_epoch = best_epoch;
  } else {
    result.best_epoch = static_cast<int>(result.history.size());
  }
  return result;
}

}  // namespace trajpred
