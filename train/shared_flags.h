// The flags several `trajpred` commands take, defined once in shared_flags.cc (each command
// lists the ones it uses), and how the commands with a table print it.
#ifndef TRAJPRED_TRAIN_SHARED_FLAGS_H_
#define TRAJPRED_TRAIN_SHARED_FLAGS_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/flags/declare.h"
#include "absl/status/status.h"
#include "absl/strings/string_view.h"

ABSL_DECLARE_FLAG(std::string, dataset);                // train, evaluate, plot
ABSL_DECLARE_FLAG(std::vector<std::string>, weights);   // predict (one), evaluate, plot
ABSL_DECLARE_FLAG(std::string, out);                    // dataset, merge, train
ABSL_DECLARE_FLAG(uint64_t, seed);                      // dataset, train
ABSL_DECLARE_FLAG(std::vector<std::string>, datasets);  // merge, dataset-stats
ABSL_DECLARE_FLAG(std::string, json);                   // evaluate, dataset-stats
ABSL_DECLARE_FLAG(std::string, precision);              // predict, evaluate
ABSL_DECLARE_FLAG(std::vector<std::string>, ngsim);     // dataset, traffic-stats
ABSL_DECLARE_FLAG(std::vector<std::string>, sumo_fcd);  // dataset, traffic-stats
ABSL_DECLARE_FLAG(double, sumo_median_y);               // dataset, traffic-stats
ABSL_DECLARE_FLAG(double, sumo_lane_width);             // dataset, traffic-stats
ABSL_DECLARE_FLAG(std::string, lanes);                  // dataset, traffic-stats
ABSL_DECLARE_FLAG(std::string, location);               // dataset, traffic-stats

namespace trajpred {

// The Markdown on stdout, then the JSON: to the --json file when one is given, else after the
// Markdown in a ```json block. The error is the file's.
absl::Status PrintMarkdownAndJson(absl::string_view markdown, absl::string_view json);

}  // namespace trajpred

#endif  // TRAJPRED_TRAIN_SHARED_FLAGS_H_
