// `trajpred merge`: dataset files → one dataset file of all their pieces, each keeping its split
// (model/dataset/merge.h), optionally only the pieces of one ego speed band.
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "model/dataset/dataset_file.h"
#include "model/dataset/merge.h"
#include "model/dataset/provenance.h"
#include "train/commands.h"
#include "train/shared_flags.h"

ABSL_FLAG(std::string, speed, "",
          "LO-HI: keep only the pieces whose ego speed at the current frame is in [LO, HI) m/s "
          "(either side may be empty: 20-)");

namespace trajpred {
namespace {

constexpr char kName[] = "merge";

int Run(const std::vector<std::string>& args) {
  if (int code; StrayArgument(kName, args, &code)) return code;
  const std::vector<std::string> paths = absl::GetFlag(FLAGS_datasets);
  const std::string out = absl::GetFlag(FLAGS_out);
  if (paths.empty()) return CommandUsageError(kName, "--datasets needs at least one file");
  for (const std::string& path : paths) {
    if (path.empty()) return CommandUsageError(kName, "--datasets has an empty file name");
  }
  if (out.empty()) return CommandUsageError(kName, "--out is required");
  MergeOptions options;
  if (const std::string speed = absl::GetFlag(FLAGS_speed); !speed.empty()) {
    absl::StatusOr<SpeedBand> band = ParseSpeedBand(speed);
    if (!band.ok())
      return CommandUsageError(kName, absl::StrCat("--speed ", band.status().message()));
    options.speed = *band;
  }

  std::vector<Dataset> datasets;
  datasets.reserve(paths.size());
  for (const std::string& path : paths) {
    absl::StatusOr<Dataset> d = ReadDatasetFile(path);
    if (!d.ok()) return CommandFailure(kName, d.status().message());
    datasets.push_back(*std::move(d));
  }
  std::vector<MergeInput> inputs;
  for (size_t k = 0; k < paths.size(); ++k)
    inputs.push_back({RecordedPath(paths[k]), &datasets[k]});
  const Dataset merged = MergeDatasets(inputs, options);
  // As for `trajpred dataset`: an empty dataset is never one anyone wants.
  if (merged.size() == 0) {
    const std::string where =
        options.speed ? absl::StrCat("in the band --speed=", SpeedBandName(*options.speed), " m/s")
                      : "in the inputs";
    return CommandFailure(kName, absl::StrCat("0 pieces ", where, "; no dataset written"));
  }
  if (absl::Status s = WriteDatasetFile(out, merged); !s.ok()) {
    return CommandFailure(kName, s.ToString());
  }
  size_t train = 0;
  for (const PieceInfo& p : merged.pieces) train += p.split == Split::kTrain;
  std::fprintf(stderr,
               "%zu pieces (train %zu, test %zu) from %zu files, %zu sources, written to %s, "
               "SHA-256 %s\n",
               merged.size(), train, merged.size() - train, paths.size(), merged.sources.size(),
               out.c_str(), DatasetSha256(merged).c_str());
  return 0;
}

}  // namespace

Command MergeCommand() {
  return {kName,
          "mix dataset files into one, each piece keeping its side of its own file's split",
          "usage: trajpred merge --datasets=A.tpds[,B.tpds...] --out=FILE [--speed=LO-HI]\n"
          "Writes the pieces of every input in order, sources listed once, the inputs and their "
          "options recorded in the header. A model trained on the result has seen only the "
          "inputs' training pieces.",
          {"datasets", "out", "speed"},
          Run};
}

}  // namespace trajpred
