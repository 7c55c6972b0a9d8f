#include "train/shared_flags.h"

#include <cstdio>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "util/file_io.h"

ABSL_FLAG(std::string, dataset, "",
          "dataset file written by `trajpred dataset` or `merge` (train: its training pieces; "
          "evaluate and plot: its test pieces)");
ABSL_FLAG(std::vector<std::string>, weights, {},
          "weights files (safetensors) written by `trajpred train`, as a comma list "
          "(a.safetensors,b.safetensors); predict takes one and, without it, uses the "
          "constant-velocity baseline");
ABSL_FLAG(std::string, out, "",
          "file to write: the dataset file (dataset, merge), the weights (train)");
ABSL_FLAG(uint64_t, seed, 1,
          "seed of the random choices: the split (dataset), the initialisation and shuffling "
          "(train)");
ABSL_FLAG(std::vector<std::string>, datasets, {},
          "dataset files as a comma list (a.tpds,b.tpds): the inputs (merge), the files to "
          "describe (dataset-stats)");
ABSL_FLAG(std::string, precision, "fp32",
          "arithmetic of the weights files' forward pass: fp32, or bf16 (bfloat16 weights and "
          "products' inputs, fp32 sums; needs a CPU with AVX512_BF16); evaluate in bf16 also "
          "gives each file's difference from fp32 over every piece of the dataset");
ABSL_FLAG(std::vector<std::string>, ngsim, {},
          "NGSIM input files as a comma list (a.txt,b.csv): the original .txt, the .csv, the "
          "combined .csv of every location; any of them gzipped");
ABSL_FLAG(std::vector<std::string>, sumo_fcd, {},
          "SUMO FCD files (sumo --fcd-output, .xml or .xml.gz) as a comma list, read into the same "
          "tracks as NGSIM (docs/DATASET.md); with --ngsim or alone");
ABSL_FLAG(double, sumo_median_y, 0,
          "SUMO FCD: the y (m) of the corridor's median-side lane border; lanes lie below it");
ABSL_FLAG(double, sumo_lane_width, 3.2, "SUMO FCD: the lane width (m) lanes are numbered by");
ABSL_FLAG(std::string, lanes, "1-4",
          "lane set for egos (dataset) or for the rows sampled (traffic-stats), e.g. 1-4 (the "
          "paper's text) or 1-5 (the main lanes), or 1,2,5");
ABSL_FLAG(std::string, location, "us-101", "for combined CSVs: the Location to keep");
ABSL_FLAG(std::string, json, "", "write the JSON here instead of after the Markdown on stdout");

namespace trajpred {

absl::Status PrintMarkdownAndJson(absl::string_view markdown, absl::string_view json) {
  std::fwrite(markdown.data(), 1, markdown.size(), stdout);
  if (const std::string path = absl::GetFlag(FLAGS_json); !path.empty()) {
    return WriteFileAtomically(path, absl::StrCat(json, "\n"));
  }
  const std::string block = absl::StrCat("\n```json\n", json, "\n```\n");
  std::fwrite(block.data(), 1, block.size(), stdout);
  return absl::OkStatus();
}

}  // namespace trajpred
