#include "model/training/trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <numeric>
#include <random>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "model/core/predictor.h"
#include "model/training/adam.h"
#include "model/training/evaluation.h"
#include "model/training/model_gradients.h"
#include "model/training/param_tensors.h"
#include "model/weights/sha256.h"

namespace trajpred {
namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// The options a checkpoint must have been written with to be resumed by this run.
std::map<std::string, std::string> RunKeys(const Dataset& data, const TrainOptions& o) {
  return {{"architecture", std::string(ArchitectureName(o.arch))},
          {"seed", absl::StrCat(o.seed)},
          {"batch", absl::StrCat(o.batch)},
          {"lr", absl::StrFormat("%.17g", o.lr)},
          {"dataset_sha256", DatasetChecksum(data)}};
}

absl::Status CheckData(const Dataset& data) {
  if (data.scenes.size() != data.size() * kSceneFloats ||
      data.futures.size() != data.size() * kFutureFloats) {
    return absl::InvalidArgumentError("dataset: scene/future arrays do not match the piece count");
  }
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
  std::mt19937_64 rng(seq);
  std::vector<size_t> order(count);
  std::iota(order.begin(), order.end(), size_t{0});
  // Fisher–Yates with a plain modulo: the same permutation with every standard library.
  for (size_t i = count; i > 1; --i) std::swap(order[i - 1], order[rng() % i]);
  return order;
}

absl::StatusOr<TrainResult> Train(const Dataset& data, const TrainOptions& o,
                                  const TrainCallbacks& callbacks) {
  if (!TraitsOf(o.arch).has_weights) {
    return absl::InvalidArgumentError(
        absl::StrCat(ArchitectureName(o.arch), " has no weights to train"));
  }
  if (o.epochs < 1) return absl::InvalidArgumentError("epochs must be at least 1");
  if (o.batch < 1) return absl::InvalidArgumentError("batch must be at least 1");
  if (!(o.lr > 0) || !std::isfinite(o.lr)) {
    return absl::InvalidArgumentError("learning rate must be positive");
  }
  if (absl::Status s = CheckData(data); !s.ok()) return s;
  const std::vector<size_t> train = PiecesOf(data, Split::kTrain);
  if (train.empty()) return absl::InvalidArgumentError("the dataset has no training pieces");

  TrainResult result;
  result.params = InitParams(o.arch, o.seed);
  Adam adam(result.params, AdamOptions{.lr = o.lr});
  const std::map<std::string, std::string> run = RunKeys(data, o);
  if (!o.checkpoint_path.empty() && std::filesystem::exists(o.checkpoint_path)) {
    absl::StatusOr<Checkpoint> c = LoadCheckpoint(o.checkpoint_path, result.params);
    if (!c.ok()) return c.status();
    for (const auto& [key, value] : run) {
      auto it = c->run.find(key);
      if (it == c->run.end() || it->second != value) {
        return absl::FailedPreconditionError(
            absl::StrCat("checkpoint '", o.checkpoint_path, "' is of another run: its ", key,
                         " is '", it == c->run.end() ? "" : it->second, "', this run's is '", value,
                         "' (delete it to start over)"));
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
  const Clock::time_point run_start = Clock::now();
  int64_t batches_done = 0;
  for (int epoch = result.resumed_epochs + 1; epoch <= o.epochs; ++epoch) {
    const Clock::time_point epoch_start = Clock::now();
    const std::vector<size_t> order = EpochOrder(train.size(), o.seed, epoch);
    double loss_sum = 0;
    for (int64_t b = 0; b < batches; ++b) {
      const size_t begin = static_cast<size_t>(b) * o.batch;
      const int n = static_cast<int>(std::min<size_t>(o.batch, train.size() - begin));
      for (int k = 0; k < n; ++k) {
        const size_t piece = train[order[begin + k]];
        std::copy_n(data.scene(piece), kSceneFloats, scenes.data() + k * kSceneFloats);
        std::copy_n(data.future(piece), kFutureFloats, futures.data() + k * kFutureFloats);
      }
      const float loss =
          LossAndGradients<float>(result.params, scenes.data(), futures.data(), n, ws, &grads);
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
      absl::StatusOr<Evaluation> e = Evaluate(*MakePredictor(result.params), data, Split::kTest);
      if (!e.ok()) return e.status();
      record.test_rmse = e->all.metres;
    }
    result.history.push_back(record);
    if (callbacks.on_epoch) callbacks.on_epoch(record);
    if (!o.checkpoint_path.empty()) {
      Checkpoint c{result.params, adam.first_moment(), adam.second_moment(),
                   adam.steps(),  result.history,      run};
      if (absl::Status s = SaveCheckpoint(o.checkpoint_path, c); !s.ok()) return s;
    }
  }
  return result;
}

}  // namespace trajpred
