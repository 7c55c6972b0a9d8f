// `trajpred crossval`: k-fold cross-validation, by vehicle or by time block. The dataset's egos
// are split into K folds (model/training/vehicle_folds.h), or its timeline into K blocks with the
// pieces near a block or sharing its vehicles dropped from training
// (model/training/time_blocked_folds.h); the dataset's own split is ignored. Each
// architecture is trained with the given recipe on K−1 folds and tested on the held-out one,
// and the constant-velocity baseline is tested on every fold. The table gives per horizon the
// mean ± sample standard deviation over folds, the 5 s range, and the RMSE pooled over every
// piece (each held out exactly once), as Markdown on stdout and JSON; then, pooled over the
// folds, the RMSE by the pieces' number of present neighbours and by the ego's lane, since
// every-vehicle datasets mix complete scenes with scenes at the road's edge.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "model/core/predictor.h"
#include "model/dataset/dataset_file.h"
#include "model/dataset/merge.h"
#include "model/dataset/provenance.h"
#include "model/training/evaluation.h"
#include "model/training/test_vehicle_masking.h"
#include "model/training/time_blocked_folds.h"
#include "model/training/trainer.h"
#include "model/training/vehicle_folds.h"
#include "train/commands.h"
#include "train/crossval_tables.h"
#include "train/mix_inputs.h"
#include "train/shared_flags.h"
#include "train/training_flags.h"
#include "util/file_io.h"

ABSL_FLAG(int32_t, folds, 5, "number of folds K (2 to 100)");
ABSL_FLAG(std::string, protocol, "vehicle",
          "vehicle (folds of whole egos), vehicle_masked (the same folds, every training slot "
          "that holds a test ego emptied) or time_blocked (contiguous time blocks; training "
          "drops the pieces within 8 s of a block's windows and those with a block's ego as ego "
          "or neighbour)");
ABSL_FLAG(std::vector<std::string>, archs,
          std::vector<std::string>({"cnn_lstm", "vanilla_lstm", "fc_lstm", "interaction_only"}),
          "architectures to train, as a comma list (constant velocity is always a row)");
ABSL_FLAG(int32_t, jobs, 1, "trainings run at once, one thread each (1 to 64)");
ABSL_FLAG(std::string, crossval_json, "", "write the JSON here (per fold and summary)");
ABSL_FLAG(int32_t, train_min_neighbours, 0,
          "train only on the pieces of the training folds with at least this many present "
          "neighbours (0 to 8; 8: complete scenes only); the test folds keep every piece, so that "
          "models trained without empty slots are compared on the same pieces");

ABSL_FLAG(double, dataset_weight, 1, "with --mix: the weight of the --dataset's training folds");
ABSL_FLAG(std::string, extra_test, "",
          "a dataset file whose test pieces every fold's models (and constant velocity) are also "
          "tested on, e.g. held-out simulated vehicles at speeds the dataset lacks");
ABSL_FLAG(bool, also_bf16, false,
          "also test every fold's trained model with the bf16 forward pass (rows NAME/bf16; "
          "needs a CPU with AVX512_BF16)");

namespace trajpred {
namespace {

constexpr char kName[] = "crossval";
int Run(const std::vector<std::string>& args) {
  if (int code; StrayArgument(kName, args, &code)) return code;
  const std::string dataset_path = absl::GetFlag(FLAGS_dataset);
  if (dataset_path.empty()) return CommandUsageError(kName, "--dataset is required");
  const int folds = absl::GetFlag(FLAGS_folds);
  if (folds < 2 || folds > 100) {
    return CommandUsageError(kName, absl::StrCat("--folds must be between 2 and 100, got ", folds));
  }
  const int jobs = absl::GetFlag(FLAGS_jobs);
  if (jobs < 1 || jobs > 64) {
    return CommandUsageError(kName, absl::StrCat("--jobs must be between 1 and 64, got ", jobs));
  }
  const int train_min_neighbours = absl::GetFlag(FLAGS_train_min_neighbours);
  if (train_min_neighbours < 0 || train_min_neighbours > kSlots - 1) {
    return CommandUsageError(kName, absl::StrCat("--train_min_neighbours must be between 0 and ",
                                                 kSlots - 1, ", got ", train_min_neighbours));
  }
  absl::StatusOr<TrainOptions> parsed = TrainOptionsFromFlags();
  if (!parsed.ok()) return CommandUsageError(kName, parsed.status().message());
  TrainOptions options = *parsed;
  const std::string protocol = absl::GetFlag(FLAGS_protocol);
  if (protocol != "vehicle" && protocol != "vehicle_masked" && protocol != "time_blocked") {
    return CommandUsageError(kName, absl::StrCat("--protocol must be vehicle, vehicle_masked or "
                                                 "time_blocked, got '",
                                                 protocol, "'"));
  }
  const bool by_vehicle = protocol != "time_blocked";
  absl::StatusOr<std::vector<MixInput>> mix = MixFromFlag();
  if (!mix.ok()) return CommandUsageError(kName, mix.status().message());
  const double dataset_weight = absl::GetFlag(FLAGS_dataset_weight);
  if (!std::isfinite(dataset_weight) || dataset_weight < 0) {
    return CommandUsageError(
        kName, absl::StrCat("--dataset_weight must be finite and ≥ 0, got ", dataset_weight));
  }
  const bool also_bf16 = absl::GetFlag(FLAGS_also_bf16);
  if (also_bf16 && !PrecisionSupported(Precision::kBf16)) {
    return CommandUsageError(kName, "--also_bf16: this CPU has no AVX512_BF16");
  }
  std::vector<std::string> models;
  for (const std::string& name : absl::GetFlag(FLAGS_archs)) {
    absl::StatusOr<Architecture> arch = ParseArchitecture(name);
    if (!arch.ok() || !TraitsOf(*arch).has_weights) {
      return CommandUsageError(kName,
                               absl::StrCat("--archs: '", name,
                                            "' is not a trainable architecture (cnn_lstm, fc_lstm, "
                                            "interaction_only, vanilla_lstm)"));
    }
    if (std::find(models.begin(), models.end(), name) != models.end()) {
      return CommandUsageError(kName, absl::StrCat("--archs: '", name, "' is listed twice"));
    }
    models.push_back(name);
  }
  auto fail = [](const absl::Status& s) { return CommandFailure(kName, s.message()); };
  // Every fold of every architecture starts from the same --init, so it must be theirs.
  std::map<std::string, std::string> init_record;
  for (const std::string& m : models) {
    TrainOptions o = options;
    o.arch = *ParseArchitecture(m);
    absl::StatusOr<std::map<std::string, std::string>> r = LoadInitFromFlags(&o);
    if (!r.ok()) return fail(r.status());
    init_record = *std::move(r);
    options.init = std::move(o.init);
    options.init_sha256 = o.init_sha256;
  }
  models.push_back(kBaseline);

  absl::StatusOr<Dataset> data = ReadDatasetFile(dataset_path);
  if (!data.ok()) return fail(data.status());
  const size_t own_pieces = data->size();
  const std::string own_sha256 = DatasetSha256(*data);
  // With --mix the files' pieces follow the dataset's own (MergeDatasets keeps the order), so
  // the folds, which are of the first own_pieces alone, keep their indices.
  nlohmann::json mix_record;
  std::vector<size_t> mix_train;  // the mix files' training pieces, in every fold's training
  if (!mix->empty()) {
    absl::StatusOr<ReadMixResult> read = ReadMixFiles(*mix);
    if (!read.ok()) return fail(read.status());
    std::vector<MergeInput> inputs = {{RecordedPath(dataset_path), &*data}};
    options.mix_weights = {dataset_weight};
    options.mix_input.assign(own_pieces, 0);
    for (size_t k = 0; k < mix->size(); ++k) {
      inputs.push_back({RecordedPath((*mix)[k].path), &read->datasets[k]});
      options.mix_weights.push_back((*mix)[k].weight);
      options.mix_input.insert(options.mix_input.end(), read->datasets[k].size(),
                               static_cast<uint32_t>(k + 1));
    }
    Dataset merged = MergeDatasets(inputs, {});
    for (size_t i = own_pieces; i < merged.size(); ++i) {
      if (merged.pieces[i].split == Split::kTrain) mix_train.push_back(i);
    }
    data = std::move(merged);
    mix_record = std::move(read->record);
  }
  absl::StatusOr<Dataset> extra;
  std::vector<size_t> extra_test;
  if (const std::string path = absl::GetFlag(FLAGS_extra_test); !path.empty()) {
    extra = ReadDatasetFile(path);
    if (!extra.ok()) return fail(extra.status());
    extra_test = PiecesOf(*extra, Split::kTest);
    if (extra_test.empty()) {
      return fail(absl::InvalidArgumentError(
          absl::StrCat("--extra_test: '", path, "' has no test pieces")));
    }
  }
  const std::vector<SlotMask> extra_masks =
      extra.ok() ? SlotMasksOf(*extra) : std::vector<SlotMask>();
  const std::vector<SlotMask> masks = SlotMasksOf(*data);
  std::vector<size_t> all(own_pieces);
  for (size_t i = 0; i < all.size(); ++i) all[i] = i;
  // Per fold: the test pieces and those that may be trained on (with the time blocks, fewer
  // than the rest).
  std::vector<TimeBlockedFold> split(folds);
  if (by_vehicle) {
    absl::StatusOr<std::vector<int>> fold_of = VehicleFolds(*data, all, folds, options.seed);
    if (!fold_of.ok()) return fail(fold_of.status());
    for (size_t i = 0; i < all.size(); ++i) {
      for (int f = 0; f < folds; ++f)
        ((*fold_of)[i] == f ? split[f].test : split[f].train).push_back(i);
    }
  } else {
    absl::StatusOr<std::vector<TimeBlockedFold>> blocks =
        TimeBlockedFolds(*data, all, TimeBlockOptions{.folds = folds});
    if (!blocks.ok()) return fail(blocks.status());
    split = *std::move(blocks);
  }
  // Pieces with too few present neighbours are tested but never trained on.
  if (train_min_neighbours > 0 && !masks.empty()) {
    for (TimeBlockedFold& f : split) {
      std::erase_if(f.train,
                    [&](size_t i) { return PresentNeighbours(masks[i]) < train_min_neighbours; });
    }
  }
  std::vector<std::vector<size_t>> test_of(folds);
  for (int f = 0; f < folds; ++f) {
    test_of[f] = split[f].test;
    split[f].train.insert(split[f].train.end(), mix_train.begin(), mix_train.end());
  }

  std::vector<Task> tasks;
  for (const std::string& m : models) {
    for (int f = 0; f < folds; ++f) tasks.push_back({m, f, {}});
  }
  const std::string trained_on = train_min_neighbours == 0
                                     ? std::string()
                                     : absl::StrCat(", trained on the pieces with at least ",
                                                    train_min_neighbours, " present neighbours");
  std::fprintf(stderr,
               "trajpred crossval: %zu pieces in %d %s folds, %zu architectures, recipe %s%s, "
               "%d job(s)\n",
               own_pieces, folds,
               protocol == "vehicle"          ? "vehicle"
               : protocol == "vehicle_masked" ? "vehicle (test egos masked in training)"
                                              : "time-blocked",
               models.size() - 1, options.recipe.c_str(), trained_on.c_str(), jobs);
  for (size_t k = 0; k < mix->size(); ++k) {
    std::fprintf(stderr, "mix input %zu: %s, weight %g (the folds' %g), %zu training pieces\n",
                 k + 1, (*mix)[k].path.c_str(), (*mix)[k].weight, dataset_weight,
                 mix_record[k]["train_pieces"].get<size_t>());
  }
  if (options.init) {
    std::fprintf(stderr, "every fold starts from %s; Adam's moments start from zero\n",
                 options.init_sha256.c_str());
  }
  if (protocol == "time_blocked") {
    for (int f = 0; f < folds; ++f) {
      std::fprintf(stderr,
                   "time block %d/%d: %zu test pieces, %zu to train on, %zu dropped by the gap, "
                   "%zu by the block's vehicles\n",
                   f + 1, folds, split[f].test.size(), split[f].train.size(),
                   split[f].dropped_by_gap, split[f].dropped_by_vehicle);
    }
  }
  for (int f = 0; f < folds; ++f) {
    if (split[f].train.empty()) {
      return fail(absl::FailedPreconditionError(absl::StrCat(
          "fold ", f + 1, " leaves no piece to train on (", split[f].dropped_by_gap,
          " dropped by the gap, ", split[f].dropped_by_vehicle,
          " by the block's vehicles): the timeline is too short for ", folds, " blocks")));
    }
  }
  const auto start = std::chrono::steady_clock::now();
  std::atomic<size_t> next{0};
  std::mutex mu;  // guards first_error and stderr
  absl::Status first_error;
  auto work = [&] {
    for (size_t t = next++; t < tasks.size(); t = next++) {
      Task& task = tasks[t];
      const auto task_start = std::chrono::steady_clock::now();
      absl::Status status;
      // The fold's test pieces, and --extra_test's, by `predictor`.
      auto test = [&](const Predictor& predictor) -> absl::Status {
        absl::StatusOr<Evaluation> e =
            EvaluateBreakdown(predictor, *data, test_of[task.fold], masks);
        if (!e.ok()) return e.status();
        task.result.eval = *std::move(e);
        if (extra.ok()) {
          absl::StatusOr<Rmse> x = EvaluatePieces(predictor, *extra, extra_test, extra_masks);
          if (!x.ok()) return x.status();
          task.result.extra = *x;
        }
        return absl::OkStatus();
      };
      if (task.model == kBaseline) {
        status = test(*MakeConstantVelocityPredictor());
      } else {
        // Train fits the kTrain pieces alone; the dropped ones are marked kTest, but only the
        // fold's own test pieces are evaluated.
        Dataset fold_data = *data;
        std::vector<SlotMask> fold_masks = masks;
        for (PieceInfo& p : fold_data.pieces) p.split = Split::kTest;
        for (size_t i : split[task.fold].train) fold_data.pieces[i].split = Split::kTrain;
        if (protocol == "vehicle_masked") {
          task.result.masked = EmptyTestVehicleSlots(fold_data, fold_masks, split[task.fold].train,
                                                     test_of[task.fold]);
        }
        TrainOptions o = options;
        o.arch = *ParseArchitecture(task.model);
        absl::StatusOr<TrainResult> trained = Train(fold_data, fold_masks, o);
        status = trained.status();
        if (trained.ok()) status = test(*MakePredictor(trained->params));
        if (status.ok() && also_bf16) {
          absl::StatusOr<std::unique_ptr<Predictor>> bf16 =
              MakePredictorIn(trained->params, Precision::kBf16);
          status = bf16.status();
          if (bf16.ok()) {
            absl::StatusOr<Evaluation> e =
                EvaluateBreakdown(**bf16, *data, test_of[task.fold], masks);
            status = e.status();
            if (e.ok()) task.result.bf16 = *std::move(e);
          }
        }
        if (status.ok()) {
          task.result.train_pieces = trained->fit_pieces.size();
          task.result.validation_pieces = trained->validation_pieces.size();
          task.result.epochs_run = static_cast<int>(trained->history.size());
          task.result.weights_epoch = trained->best_epoch;
        }
      }
      task.result.seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - task_start).count();
      std::lock_guard<std::mutex> lock(mu);
      if (!status.ok()) {
        if (first_error.ok()) {
          first_error = absl::Status(
              status.code(),
              absl::StrCat(task.model, ", fold ", task.fold + 1, ": ", status.message()));
        }
        next = tasks.size();
        return;
      }
      std::fprintf(stderr, "%s fold %d/%d: %zu test pieces, 5 s RMSE %.3f m", task.model.c_str(),
                   task.fold + 1, folds, test_of[task.fold].size(), task.result.eval.all.metres[4]);
      if (task.model != kBaseline) {
        std::fprintf(stderr, " (weights of epoch %d of %d, %.0f s)", task.result.weights_epoch,
                     task.result.epochs_run, task.result.seconds);
      }
      std::fprintf(stderr, "\n");
    }
  };
  std::vector<std::thread> threads;
  for (int j = 0; j < std::min<int>(jobs, static_cast<int>(tasks.size())); ++j) {
    threads.emplace_back(work);
  }
  for (std::thread& t : threads) t.join();
  if (!first_error.ok()) return fail(first_error);
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  // The bf16 evaluations become rows of their own, before the baseline (which stays last).
  if (also_bf16) {
    std::vector<std::string> with_bf16;
    const size_t trained_tasks = tasks.size();
    for (const std::string& m : models) {
      with_bf16.push_back(m);
      if (m == kBaseline) continue;
      with_bf16.push_back(m + "/bf16");
      for (size_t t = 0; t < trained_tasks; ++t) {
        if (tasks[t].model != m) continue;
        Task row = tasks[t];
        row.model = m + "/bf16";
        row.result.eval = *row.result.bf16;
        row.result.extra.reset();
        tasks.push_back(std::move(row));
      }
    }
    models = std::move(with_bf16);
  }
  nlohmann::json recipe = nlohmann::json::object();
  for (const auto& [k, v] : RecipeMetadata(options)) recipe[k] = v;
  nlohmann::json json = {{"dataset", dataset_path},
                         {"dataset_sha256", own_sha256},
                         {"pieces", own_pieces},
                         {"folds", folds},
                         {"protocol", protocol},
                         {"fold_seed", options.seed},
                         {"recipe", recipe},
                         {"train_min_neighbours", train_min_neighbours},
                         {"horizons_s", {1, 2, 3, 4, 5}},
                         {"wall_seconds", std::round(wall * 10) / 10},
                         {"models", nlohmann::json::array()}};
  for (const auto& [k, v] : init_record) json["init"][k] = v;
  if (!mix->empty()) {
    json["mix"] = mix_record;
    json["dataset_weight"] = dataset_weight;
  }
  std::string dropped;
  if (protocol == "vehicle_masked") {
    // Every architecture of a fold empties the same slots; the first's counts stand for all.
    std::vector<std::string> per_fold;
    for (int f = 0; f < folds; ++f) {
      const MaskedTestVehicles& m = tasks[f].result.masked;
      json["fold_masking"].push_back({{"fold", f + 1},
                                      {"slots_emptied", m.slots_emptied},
                                      {"training_pieces_touched", m.pieces_touched},
                                      {"train_pieces", split[f].train.size()}});
      per_fold.push_back(absl::StrCat(m.slots_emptied, " in ", m.pieces_touched));
    }
    dropped = absl::StrCat("; slots of the test egos emptied in the training pieces, per fold: ",
                           absl::StrJoin(per_fold, ", "));
  }
  if (protocol == "time_blocked") {
    json["gap_s"] = 8;
    std::vector<std::string> per_fold;
    for (int f = 0; f < folds; ++f) {
      json["fold_splits"].push_back({{"fold", f + 1},
                                     {"test_pieces", split[f].test.size()},
                                     {"train_pieces", split[f].train.size()},
                                     {"dropped_by_gap", split[f].dropped_by_gap},
                                     {"dropped_by_vehicle", split[f].dropped_by_vehicle}});
      per_fold.push_back(absl::StrCat(split[f].dropped_by_gap, "+", split[f].dropped_by_vehicle));
    }
    dropped = absl::StrCat(
        "; training pieces dropped per fold by the 8 s gap + by the block's vehicles: ",
        absl::StrJoin(per_fold, ", "));
  }
  std::string md = absl::StrCat(
      "RMSE (m) on held-out ", by_vehicle ? "vehicles, " : "time blocks, ", folds,
      by_vehicle ? "-fold vehicle cross-validation of " : "-fold time-blocked cross-validation of ",
      dataset_path, " (", own_pieces, " pieces, recipe ", options.recipe, trained_on, dropped,
      mix->empty()
          ? ""
          : absl::StrCat("; trained with --mix, ", mix_train.size(), " more training pieces"),
      "): mean ± sd over folds, the 5 s range over folds, and pooled over every piece\n\n",
      "| model | 1 s | 2 s | 3 s | 4 s | 5 s | 5 s min–max | pooled 5 s |\n",
      "|---|---|---|---|---|---|---|---|\n");
  for (const std::string& m : models) {
    nlohmann::json per_fold = nlohmann::json::array();
    std::array<std::vector<double>, kHorizons> by_horizon;
    std::array<double, kHorizons> squares = {};
    int64_t pieces = 0;
    for (const Task& t : tasks) {
      if (t.model != m) continue;
      const Rmse& rmse = t.result.eval.all;
      nlohmann::json f = {{"fold", t.fold + 1},
                          {"test_pieces", rmse.pieces},
                          {"rmse_m", rmse.metres},
                          {"seconds", std::round(t.result.seconds * 10) / 10}};
      if (m != kBaseline) {
        f["train_pieces"] = t.result.train_pieces;
        f["validation_pieces"] = t.result.validation_pieces;
        f["epochs_run"] = t.result.epochs_run;
        f["weights_epoch"] = t.result.weights_epoch;
      }
      per_fold.push_back(f);
      pieces += rmse.pieces;
      for (int h = 0; h < kHorizons; ++h) {
        const double v = rmse.metres[h];
        by_horizon[h].push_back(v);
        squares[h] += v * v * static_cast<double>(rmse.pieces);
      }
    }
    nlohmann::json mean = nlohmann::json::array(), sd = nlohmann::json::array(),
                   lo = nlohmann::json::array(), hi = nlohmann::json::array(),
                   pooled = nlohmann::json::array();
    absl::StrAppend(&md, "| ", m);
    for (int h = 0; h < kHorizons; ++h) {
      const std::vector<double>& v = by_horizon[h];
      mean.push_back(Mean(v));
      sd.push_back(SampleSd(v));
      lo.push_back(*std::min_element(v.begin(), v.end()));
      hi.push_back(*std::max_element(v.begin(), v.end()));
      pooled.push_back(std::sqrt(squares[h] / static_cast<double>(pieces)));
      absl::StrAppendFormat(&md, " | %.2f ± %.2f", Mean(v), SampleSd(v));
    }
    absl::StrAppendFormat(&md, " | %.2f–%.2f | %.2f |\n", lo[4].get<double>(), hi[4].get<double>(),
                          pooled[4].get<double>());
    const Pooled groups = PoolGroups(tasks, m);
    nlohmann::json by_neighbours = nlohmann::json::object(), by_lane = nlohmann::json::object();
    for (const auto& [k, rmse] : groups.by_neighbours) by_neighbours[absl::StrCat(k)] = Json(rmse);
    for (const auto& [lane, rmse] : groups.by_lane) by_lane[absl::StrCat(lane)] = Json(rmse);
    json["models"].push_back({{"model", m},
                              {"folds", per_fold},
                              {"mean_m", mean},
                              {"sd_m", sd},
                              {"min_m", lo},
                              {"max_m", hi},
                              {"pooled_m", pooled},
                              {"pooled_by_neighbours", by_neighbours},
                              {"pooled_by_lane", by_lane}});
  }
  if (extra.ok()) {
    absl::StrAppend(&md, "\nOn the ", extra_test.size(), " test pieces of ",
                    absl::GetFlag(FLAGS_extra_test), ": mean ± sd over the folds' models\n\n",
                    "| model | 1 s | 2 s | 3 s | 4 s | 5 s |\n|---|---|---|---|---|---|\n");
    json["extra_test"] = {{"dataset", absl::GetFlag(FLAGS_extra_test)},
                          {"dataset_sha256", DatasetSha256(*extra)},
                          {"test_pieces", extra_test.size()}};
    for (const std::string& m : models) {
      std::array<std::vector<double>, kHorizons> by_horizon;
      for (const Task& t : tasks) {
        if (t.model != m || !t.result.extra) continue;
        for (int h = 0; h < kHorizons; ++h) by_horizon[h].push_back(t.result.extra->metres[h]);
      }
      if (by_horizon[0].empty()) continue;
      nlohmann::json mean = nlohmann::json::array(), sd = nlohmann::json::array();
      absl::StrAppend(&md, "| ", m);
      for (int h = 0; h < kHorizons; ++h) {
        mean.push_back(Mean(by_horizon[h]));
        sd.push_back(SampleSd(by_horizon[h]));
        absl::StrAppendFormat(&md, " | %.2f ± %.2f", Mean(by_horizon[h]), SampleSd(by_horizon[h]));
      }
      absl::StrAppend(&md, " |\n");
      json["extra_test"]["models"].push_back({{"model", m}, {"mean_m", mean}, {"sd_m", sd}});
    }
  }
  // As `trajpred evaluate` prints them: by neighbours only when the dataset has empty slots.
  if (!masks.empty()) {
    GroupTable(md, tasks, models, "present neighbours", &Pooled::by_neighbours,
               /*largest_first=*/true);
  }
  if (!GroupTable(md, tasks, models, "lane", &Pooled::by_lane, /*largest_first=*/false)) {
    absl::StrAppend(&md, "\nBy lane: none, the pieces do not record the ego's lane\n");
  }
  absl::StrAppendFormat(&md, "\n%.0f s wall time, %d job(s)\n", wall, jobs);
  std::fputs(md.c_str(), stdout);
  if (const std::string path = absl::GetFlag(FLAGS_crossval_json); !path.empty()) {
    if (absl::Status s = WriteFileAtomically(path, json.dump(2) + "\n"); !s.ok()) return fail(s);
  }
  return 0;
}

}  // namespace

Command CrossvalCommand() {
  std::vector<std::string> flags = {"dataset",
                                    "folds",
                                    "protocol",
                                    "archs",
                                    "jobs",
                                    "crossval_json",
                                    "train_min_neighbours",
                                    "mix",
                                    "dataset_weight",
                                    "extra_test",
                                    "also_bf16"};
  for (std::string& f : TrainingFlagNames()) flags.push_back(std::move(f));
  return {kName, "k-fold cross-validation (by vehicle or time block) of the architectures",
          "usage: trajpred crossval --dataset=FILE [--folds=5] [--protocol=vehicle] "
          "[--archs=cnn_lstm,vanilla_lstm] [training flags]\n"
          "Splits the dataset's egos (the split it was written with is ignored) into K folds of "
          "whole vehicles, trains each architecture with the recipe on K-1 folds and tests it on "
          "the held-out fold, and reports per horizon the RMSE's mean and spread over the folds "
          "beside the constant-velocity baseline, as Markdown and JSON. --seed picks the folds "
          "and seeds the training. --protocol=time_blocked instead cuts each recording's "
          "timeline into K contiguous blocks and drops from training the pieces whose 8 s "
          "window comes within 8 s of a block's windows and those with a block's ego as ego or "
          "neighbour, so no test vehicle or second is seen in training; the counts dropped are "
          "reported. --protocol=vehicle_masked keeps the vehicle folds but empties every slot "
          "of a training piece that holds a test ego, so that no test vehicle's track is a "
          "training input. --init starts every fold from the same weights (--epochs=0 tests them "
          "as they are); --mix adds training data from other files to every fold; --extra_test "
          "also tests every fold's models on another file's test pieces; --also_bf16 adds the "
          "bf16 forward pass's rows.",
          flags, Run};
}

}  // namespace trajpred
