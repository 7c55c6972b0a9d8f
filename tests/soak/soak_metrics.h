// The server's Prometheus endpoint as the soak reads it: one plain HTTP/1.0 GET on 127.0.0.1 and
// the sum of a counter's samples.
#ifndef TRAJPRED_TESTS_SOAK_SOAK_METRICS_H_
#define TRAJPRED_TESTS_SOAK_SOAK_METRICS_H_

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/time/time.h"

namespace trajpred::soak {

// The body of GET http://127.0.0.1:PORT/metrics; Unavailable (naming the port) when the
// connection, the request or the `timeout` fails, or the status is not 200.
absl::StatusOr<std::string> ScrapeMetrics(int port, absl::Duration timeout);

// The sum of every sample of metric `name` (exactly that name, any labels) whose label set holds
// `label` (e.g. result="ok"; empty: every sample), in Prometheus text format.
double SumSamples(absl::string_view text, absl::string_view name, absl::string_view label);

}  // namespace trajpred::soak

#endif  // TRAJPRED_TESTS_SOAK_SOAK_METRICS_H_
