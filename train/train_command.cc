// `trajpred train`: trains one architecture on a dataset file's training pieces and writes a
// servable weights file whose metadata records where it came from and how well it does.
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "util/file_io.h"
#include "model/core/predictor.h"
#include "model/dataset/dataset_file.h"
#include "model/training/evaluation.h"
#include "model/training/trainer.h"
#include "model/weights/model_file.h"
#include "model/weights/safetensors.h"
#include "model/weights/sha256.h"
#include "train/args.h"
#include "train/commands.h"

namespace trajpred {
namespace {

const std::vector<FlagSpec>& Flags() {
  static const std::vector<FlagSpec> kFlags = {
      {"dataset", "dataset file written by `trajpred dataset`", ""},
      {"arch", "cnn_lstm, fc_lstm, interaction_only or vanilla_lstm", ""},
      {"out", "weights file to write (safetensors)", ""},
      {"epochs", "passes over the training pieces", "20"},
      {"batch", "pieces per Adam step", "8"},
      {"lr", "Adam learning rate", "0.001"},
      {"seed", "seed of the initialisation and the shuffling", "1"},
      {"csv", "per-epoch CSV to write (epoch, loss, seconds, test RMSE with --validate)", ""},
      {"checkpoint", "checkpoint written after every epoch and resumed from if present", ""},
      {"validate", "evaluate on the test pieces after every epoch (monitoring only)", "", false,
       true},
      {"quiet", "no progress line", "", false, true},
      {"help", "print this help", "", false, true},
  };
  return kFlags;
}

std::string Duration(double seconds) {
  const int s = static_cast<int>(std::lround(seconds));
  return s >= 60 ? absl::StrFormat("%dm%02ds", s / 60, s % 60) : absl::StrFormat("%ds", s);
}

int Fail(const absl::Status& s) {
  std::fprintf(stderr, "trajpred train: %s\n", std::string(s.message()).c_str());
  return 1;
}

}  // namespace

int TrainCommand(int argc, char** argv, int first) {
  absl::StatusOr<Args> args = Args::Parse(argc, argv, first, Flags());
  const bool usage_error =
      !args.ok() ||
      (!args->Has("help") && (!args->Has("dataset") || !args->Has("arch") || !args->Has("out")));
  if (usage_error || args->Has("help")) {
    if (!args.ok()) {
      std::fprintf(stderr, "trajpred train: %s\n", std::string(args.status().message()).c_str());
    } else if (usage_error) {
      std::fprintf(stderr, "trajpred train: --dataset, --arch and --out are required\n");
    }
    std::printf("usage: trajpred train --dataset FILE --arch ARCH --out FILE [flags]\n%s",
                Args::Usage(Flags()).c_str());
    return usage_error ? 2 : 0;
  }
  TrainOptions options;
  absl::StatusOr<Architecture> arch = ParseArchitecture(args->Get("arch"));
  if (!arch.ok()) return Fail(arch.status());
  options.arch = *arch;
  absl::StatusOr<int64_t> epochs = args->GetInt("epochs"), batch = args->GetInt("batch"),
                          seed = args->GetInt("seed");
  absl::StatusOr<double> lr = args->GetDouble("lr");
  for (const absl::Status& s : {epochs.status(), batch.status(), seed.status(), lr.status()}) {
    if (!s.ok()) return Fail(s);
  }
  if (*epochs < 1 || *epochs > 100000)
    return Fail(absl::InvalidArgumentError("--epochs must be 1..100000"));
  if (*batch < 1 || *batch > 65536)
    return Fail(absl::InvalidArgumentError("--batch must be 1..65536"));
  if (*seed < 0) return Fail(absl::InvalidArgumentError("--seed must be ≥ 0"));
  options.epochs = static_cast<int>(*epochs);
  options.batch = static_cast<int>(*batch);
  options.seed = static_cast<uint64_t>(*seed);
  options.lr = *lr;
  options.checkpoint_path = args->Get("checkpoint");
  options.validate = args->Has("validate");

  const std::string dataset_path = args->Get("dataset");
  absl::StatusOr<std::string> bytes = ReadFileBytes(dataset_path);
  if (!bytes.ok()) return Fail(bytes.status());
  absl::StatusOr<Dataset> data = ParseDataset(*bytes);
  if (!data.ok())
    return Fail(
        absl::InvalidArgumentError(absl::StrCat(dataset_path, ": ", data.status().message())));
  const size_t train_pieces = PiecesOf(*data, Split::kTrain).size();
  const size_t test_pieces = PiecesOf(*data, Split::kTest).size();

  std::FILE* csv = nullptr;
  if (args->Has("csv")) {
    csv = std::fopen(args->Get("csv").c_str(), "w");
    if (csv == nullptr)
      return Fail(absl::NotFoundError(absl::StrCat("cannot write '", args->Get("csv"), "'")));
    std::fprintf(csv, "epoch,train_loss,seconds%s\n",
                 options.validate
                     ? ",test_rmse_1s_m,test_rmse_2s_m,test_rmse_3s_m,test_rmse_4s_m,test_rmse_5s_m"
                     : "");
  }
  const bool quiet = args->Has("quiet");
  std::fprintf(stderr,
               "trajpred train: %s on %zu training pieces (%zu test), %d epochs, batch %d, lr %g, "
               "seed %llu\n",
               std::string(ArchitectureName(options.arch)).c_str(), train_pieces, test_pieces,
               options.epochs, options.batch, options.lr,
               static_cast<unsigned long long>(options.seed));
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
    if (r.test_rmse) {
      rmse = absl::StrFormat("  test RMSE 1–5 s: %.3f %.3f %.3f %.3f %.3f m", (*r.test_rmse)[0],
                             (*r.test_rmse)[1], (*r.test_rmse)[2], (*r.test_rmse)[3],
                             (*r.test_rmse)[4]);
    }
    if (!quiet) std::fprintf(stderr, "\r\033[K");
    std::fprintf(stderr, "epoch %d: loss %.6g (%.1f s)%s\n", r.epoch, r.train_loss, r.seconds,
                 rmse.c_str());
    if (csv != nullptr) {
      std::fprintf(csv, "%d,%.9g,%.3f", r.epoch, r.train_loss, r.seconds);
      if (r.test_rmse) {
        for (double v : *r.test_rmse) std::fprintf(csv, ",%.6f", v);
      }
      std::fprintf(csv, "\n");
      std::fflush(csv);
    }
  };
  absl::StatusOr<TrainResult> result = Train(*data, options, callbacks);
  if (csv != nullptr) std::fclose(csv);
  if (!result.ok()) return Fail(result.status());

  std::map<std::string, std::string> metadata = {
      {"trainer", "trajpred train (C++, the serving layers)"},
      {"dataset", dataset_path},
      {"dataset_sha256", Sha256Hex(*bytes)},
      {"dataset_options", nlohmann::json(data->options).dump()},
      {"split", data->options.count("split") ? data->options.at("split") : "unknown"},
      {"train_pieces", absl::StrCat(train_pieces)},
      {"test_pieces", absl::StrCat(test_pieces)},
      {"epochs", absl::StrCat(options.epochs)},
      {"batch", absl::StrCat(options.batch)},
      {"lr", absl::StrFormat("%g", options.lr)},
      {"seed", absl::StrCat(options.seed)},
      {"loss", "20*dx^2 + 0.5*dy^2 (feet), mean"},
      {"final_train_loss", absl::StrFormat("%.6g", result->history.back().train_loss)},
  };
  nlohmann::json sources = nlohmann::json::array();
  for (const DatasetSource& src : data->sources) {
    sources.push_back({{"path", src.path}, {"sha256", src.sha256}});
  }
  metadata["dataset_sources"] = sources.dump();
  double seconds = 0;
  for (const EpochRecord& r : result->history) seconds += r.seconds;
  metadata["training_seconds"] = absl::StrFormat("%.1f", seconds);
  if (test_pieces > 0) {
    absl::StatusOr<Evaluation> e = Evaluate(*MakePredictor(result->params), *data, Split::kTest);
    if (!e.ok()) return Fail(e.status());
    nlohmann::json rmse = nlohmann::json::array();
    for (double v : e->all.metres) rmse.push_back(std::round(v * 1e4) / 1e4);
    metadata["test_rmse_m_1s_to_5s"] = rmse.dump();
    std::fprintf(stderr, "test RMSE (m) at 1–5 s over %zu pieces: %s\n", test_pieces,
                 rmse.dump().c_str());
  }
  if (absl::Status s = SaveModelFile(args->Get("out"), result->params, metadata); !s.ok()) {
    return Fail(s);
  }
  std::fprintf(stderr, "wrote %s\n", args->Get("out").c_str());
  return 0;
}

}  // namespace trajpred
