// `trajpred train`: trains one architecture on a dataset file's training pieces and writes a
// servable weights file whose metadata records where it came from and how well it does.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "model/core/predictor.h"
#include "model/core/trained_range.h"
#include "model/dataset/dataset_file.h"
#include "model/dataset/merge.h"
#include "model/dataset/provenance.h"
#include "model/training/evaluation.h"
#include "model/training/trainer.h"
#include "model/weights/model_file.h"
#include "train/commands.h"
#include "train/in_sample.h"
#include "train/mix_inputs.h"
#include "train/shared_flags.h"
#include "train/training_flags.h"
#include "util/version.h"

ABSL_FLAG(std::string, arch, "",
          "architecture: cnn_lstm, fc_lstm, interaction_only or vanilla_lstm");
ABSL_FLAG(std::string, csv, "",
          "per-epoch CSV to write (epoch, loss, seconds, validation RMSE with --validation, test "
          "RMSE with --validate)");
ABSL_FLAG(std::string, checkpoint, "",
          "checkpoint written after every epoch and resumed from if present");
ABSL_FLAG(bool, validate, false,
          "evaluate on the test pieces after every epoch (monitoring only: nothing is chosen by "
          "it)");
ABSL_FLAG(bool, quiet, false, "no progress line");

namespace trajpred {
namespace {

constexpr char kName[] = "train";

std::string Duration(double seconds) {
  const int s = static_cast<int>(std::lround(seconds));
  return s >= 60 ? absl::StrFormat("%dm%02ds", s / 60, s % 60) : absl::StrFormat("%ds", s);
}

int Fail(const absl::Status& s) { return CommandFailure(kName, s.message()); }

std::vector<std::string> TrainFlags() {
  std::vector<std::string> flags = {"dataset", "mix", "arch", "out"};
  for (std::string& f : TrainingFlagNames()) flags.push_back(std::move(f));
  for (const char* f : {"csv", "checkpoint", "validate", "quiet"}) flags.push_back(f);
  return flags;
}

// The mix's inputs merged into one dataset (MergeDatasets keeps their order, so the pieces of
// input k follow those of input k − 1), with the input of every piece in options->mix_input.
absl::StatusOr<Dataset> ReadMix(const std::vector<MixInput>& mix, TrainOptions* options,
                                nlohmann::json* record) {
  absl::StatusOr<ReadMixResult> read = ReadMixFiles(mix);
  if (!read.ok()) return read.status();
  std::vector<MergeInput> inputs;
  for (size_t k = 0; k < mix.size(); ++k) {
    inputs.push_back({RecordedPath(mix[k].path), &read->datasets[k]});
    options->mix_weights.push_back(mix[k].weight);
    options->mix_input.insert(options->mix_input.end(), read->datasets[k].size(),
                              static_cast<uint32_t>(k));
  }
  *record = std::move(read->record);
  return MergeDatasets(inputs, {});
}

int Run(const std::vector<std::string>& args) {
  if (int code; StrayArgument(kName, args, &code)) return code;
  const std::string dataset_path = absl::GetFlag(FLAGS_dataset);
  const std::string out_path = absl::GetFlag(FLAGS_out);
  absl::StatusOr<std::vector<MixInput>> mix = MixFromFlag();
  if (!mix.ok()) return CommandUsageError(kName, mix.status().message());
  if (dataset_path.empty() == mix->empty()) {
    return CommandUsageError(kName, "give either --dataset or --mix (and not both)");
  }
  if (out_path.empty()) return CommandUsageError(kName, "--out is required");
  if (absl::GetFlag(FLAGS_arch).empty()) return CommandUsageError(kName, "--arch is required");
  absl::StatusOr<TrainOptions> parsed = TrainOptionsFromFlags();
  if (!parsed.ok()) return CommandUsageError(kName, parsed.status().message());
  TrainOptions options = *std::move(parsed);
  absl::StatusOr<Architecture> arch = ParseArchitecture(absl::GetFlag(FLAGS_arch));
  if (!arch.ok())
    return CommandUsageError(kName, absl::StrCat("--arch: ", arch.status().message()));
  options.arch = *arch;
  options.checkpoint_path = absl::GetFlag(FLAGS_checkpoint);
  options.validate = absl::GetFlag(FLAGS_validate);
  absl::StatusOr<std::map<std::string, std::string>> init_record = LoadInitFromFlags(&options);
  if (!init_record.ok()) return Fail(init_record.status());

  nlohmann::json mix_record;
  absl::StatusOr<Dataset> data =
      mix->empty() ? ReadDatasetFile(dataset_path) : ReadMix(*mix, &options, &mix_record);
  if (!data.ok()) return Fail(data.status());
  std::vector<std::string> mix_paths;
  for (const MixInput& m : *mix) mix_paths.push_back(RecordedPath(m.path));
  const std::string dataset_record =
      mix->empty() ? RecordedPath(dataset_path) : absl::StrJoin(mix_paths, ",");
  const size_t train_pieces = PiecesOf(*data, Split::kTrain).size();
  const size_t test_pieces = PiecesOf(*data, Split::kTest).size();

  std::FILE* csv = nullptr;
  if (const std::string csv_path = absl::GetFlag(FLAGS_csv); !csv_path.empty()) {
    csv = std::fopen(csv_path.c_str(), "w");
    if (csv == nullptr)
      return Fail(absl::NotFoundError(absl::StrCat("--csv: cannot write '", csv_path, "'")));
    std::fprintf(csv, "epoch,train_loss,seconds%s%s\n",
                 options.validation_fraction > 0 ? ",validation_rmse_1s_m,validation_rmse_2s_m,"
                                                   "validation_rmse_3s_m,validation_rmse_4s_m,"
                                                   "validation_rmse_5s_m"
                                                 : "",
                 options.validate
                     ? ",test_rmse_1s_m,test_rmse_2s_m,test_rmse_3s_m,test_rmse_4s_m,test_rmse_5s_m"
                     : "");
  }
  const bool quiet = absl::GetFlag(FLAGS_quiet);
  std::fprintf(
      stderr,
      "trajpred train: %s, recipe %s, on %zu training pieces (%zu test), %d epochs%s, "
      "batch %d, lr %g, seed %llu\n",
      std::string(ArchitectureName(options.arch)).c_str(), options.recipe.c_str(), train_pieces,
      test_pieces, options.epochs,
      options.early_stopping > 0
          ? absl::StrCat(" at most (early stopping, patience ", options.early_stopping, ")").c_str()
          : "",
      options.batch, options.lr, static_cast<unsigned long long>(options.seed));
  if (options.init) {
    std::fprintf(stderr,
                 "starting from the --init weights (SHA-256 %s); Adam's moments start "
                 "from zero\n",
                 options.init_sha256.c_str());
  }
  for (size_t k = 0; k < mix->size(); ++k) {
    std::fprintf(stderr, "mix input %zu: %s, weight %g, %zu training pieces\n", k + 1,
                 (*mix)[k].path.c_str(), (*mix)[k].weight,
                 mix_record[k]["train_pieces"].get<size_t>());
  }
  double last_print = -1;
  TrainCallbacks callbacks;
  callbacks.on_batch = [&](const TrainProgress& p) {
    if (quiet || (p.elapsed_seconds - last_print < 0.5 && p.batch != p.batches)) return;
    last_print = p.elapsed_seconds;
    std::fprintf(stderr, "\repoch %d/%d  batch %lld/%lld  loss %.4g  elapsed %s  ETA %s   ",
                 p.epoch, p.epochs, static_cast<long long>(p.batch),
                 static_cast<long long>(p.batches), p.epoch_loss,
                 Duration(p.elapsed_seconds).c_str(), Duration(p.eta_seconds).c_str());
  };
  callbacks.on_epoch = [&](const EpochRecord& r) {
    std::string rmse;
    auto append = [&rmse](const char* what, const std::array<double, kHorizons>& v) {
      absl::StrAppendFormat(&rmse, "  %s RMSE 1–5 s: %.3f %.3f %.3f %.3f %.3f m", what, v[0], v[1],
                            v[2], v[3], v[4]);
    };
    if (r.validation_rmse) append("validation", *r.validation_rmse);
    if (r.test_rmse) append("test", *r.test_rmse);
    if (!quiet) std::fprintf(stderr, "\r\033[K");
    std::fprintf(stderr, "epoch %d: loss %.6g (%.1f s)%s\n", r.epoch, r.train_loss, r.seconds,
                 rmse.c_str());
    if (csv != nullptr) {
      std::fprintf(csv, "%d,%.9g,%.3f", r.epoch, r.train_loss, r.seconds);
      if (r.validation_rmse) {
        for (double v : *r.validation_rmse) std::fprintf(csv, ",%.6f", v);
      }
      if (r.test_rmse) {
        for (double v : *r.test_rmse) std::fprintf(csv, ",%.6f", v);
      }
      std::fprintf(csv, "\n");
      std::fflush(csv);
    }
  };
  const std::vector<SlotMask> masks = SlotMasksOf(*data);
  absl::StatusOr<TrainResult> result = Train(*data, masks, options, callbacks);
  if (csv != nullptr) std::fclose(csv);
  if (!result.ok()) return Fail(result.status());

  std::map<std::string, std::string> metadata = {
      {"trainer", "trajpred train (C++, the serving layers)"},
      {"trainer_version", std::string(ProjectVersion())},
      {"trainer_commit", std::string(GitCommit())},
      {"dataset", dataset_record},
      {"dataset_sha256", DatasetSha256(*data)},
      {"dataset_options", nlohmann::json(data->options).dump()},
      {"split", data->options.count("split") ? data->options.at("split") : "unknown"},
      {"train_pieces", absl::StrCat(train_pieces)},
      {"test_pieces", absl::StrCat(test_pieces)},
      {"loss", "20*dx^2 + 0.5*dy^2 (feet), mean"},
      {"final_train_loss", absl::StrFormat("%.6g", result->history.back().train_loss)},
      {"epochs_run", absl::StrCat(result->history.size())},
      {"weights_epoch", absl::StrCat(result->best_epoch)},
      {kTrainingEgosKey, TrainingEgosRecord(*data, PiecesOf(*data, Split::kTrain))},
  };
  // The ego motion of the pieces the weights were fitted on: the server and `predict` flag the
  // scenes outside it.
  if (result->trained_range) metadata[kTrainedRangeKey] = TrainedRangeJson(*result->trained_range);
  metadata.merge(RecipeMetadata(options));
  metadata.merge(*init_record);
  if (!mix->empty()) metadata["mix"] = mix_record.dump();
  // What the server reads to know that the model has learnt empty slots.
  if (result->trained_with_empty_slots) metadata[kEmptySlotsKey] = kEmptySlotsTrained;
  if (!result->validation_pieces.empty()) {
    metadata["validation_pieces"] = absl::StrCat(result->validation_pieces.size());
    const EpochRecord& chosen = result->history[result->best_epoch - 1];
    if (chosen.validation_rmse) {
      nlohmann::json v = nlohmann::json::array();
      for (double x : *chosen.validation_rmse) v.push_back(std::round(x * 1e4) / 1e4);
      metadata["validation_rmse_m_1s_to_5s"] = v.dump();
    }
  }
  nlohmann::json sources = nlohmann::json::array();
  for (const DatasetSource& src : data->sources) {
    // Datasets written before paths were recorded portably may hold absolute ones.
    const std::filesystem::path path(src.path);
    sources.push_back({{"path", path.is_absolute() ? path.filename().string() : src.path},
                       {"sha256", src.sha256}});
  }
  metadata["dataset_sources"] = sources.dump();
  double seconds = 0;
  for (const EpochRecord& r : result->history) seconds += r.seconds;
  metadata["training_seconds"] = absl::StrFormat("%.1f", seconds);
  if (test_pieces > 0) {
    absl::StatusOr<Evaluation> e =
        Evaluate(*MakePredictor(result->params), *data, Split::kTest, masks);
    if (!e.ok()) return Fail(e.status());
    nlohmann::json rmse = nlohmann::json::array();
    for (double v : e->all.metres) rmse.push_back(std::round(v * 1e4) / 1e4);
    metadata["test_rmse_m_1s_to_5s"] = rmse.dump();
    std::fprintf(stderr, "test RMSE (m) at 1–5 s over %zu pieces: %s\n", test_pieces,
                 rmse.dump().c_str());
  }
  if (absl::Status s = SaveModelFile(out_path, result->params, metadata); !s.ok()) {
    return Fail(s);
  }
  std::fprintf(stderr, "wrote %s (the weights of epoch %d of %zu)\n", out_path.c_str(),
               result->best_epoch, result->history.size());
  return 0;
}

}  // namespace

Command TrainCommand() {
  return {kName, "train one architecture on a dataset file and write its weights",
          "usage: trajpred train (--dataset=FILE | --mix=FILE:W,...) --arch=ARCH --out=FILE "
          "[flags]\n"
          "Trains on the dataset's training pieces (Adam, loss 20 dx^2 + 0.5 dy^2 in feet) and "
          "writes a servable weights file whose metadata records the dataset (path, SHA-256 of "
          "its pieces, options, sources), the options, the trainer's version and commit, and the "
          "test RMSE. --recipe=paper (the default) is the paper's protocol; --recipe=improved "
          "adds early stopping on validation vehicles, AdamW, mirror and neighbour noise; the "
          "recipe and every value it set are recorded too, with the epoch the weights are from. "
          "For fine-tuning, "
          "--init starts from a pre-trained weights file of the same architecture, --freeze and "
          "--lr_scale hold or slow the layer groups encoder (emb, enc), ego (fc_e), interaction "
          "(conv1, conv2, fc_i, fc_n) and decoder (dec, out); --mix trains on a weighted mix of "
          "dataset files instead. All are recorded.",
          TrainFlags(), Run};
}

}  // namespace trajpred
