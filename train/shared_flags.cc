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
