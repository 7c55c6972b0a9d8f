// The NGSIM reader on arbitrary bytes: any of its three shapes, plain or gzip. The first byte
// chooses the options (bit 0 strict, bit 1 the location "us-80" instead of "us-101"); the rest is
// the file. The gzip cap is lowered to 1 MiB so that a bomb is refused within the run's memory.
// Whatever is accepted must hold the reader's promises: tracks sorted and gap-free at 100 ms,
// rows accounted for in the report.
#include <algorithm>

#include "model/ngsim/ngsim_reader.h"
#include "tests/fuzz/fuzz_util.h"
#include "tests/fuzz/recording_checks.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace trajpred;
  if (size == 0) return 0;
  NgsimReadOptions options;
  options.strict = (data[0] & 1) != 0;
  options.location = (data[0] & 2) != 0 ? "us-80" : "us-101";
  options.max_inflated_bytes = int64_t{1} << 20;
  const absl::string_view bytes = fuzz::AsBytes(data + 1, size - 1);

  absl::StatusOr<NgsimFile> file = ParseNgsim("fuzz.csv", bytes, options);
  if (!file.ok()) {
    FUZZ_CHECK(!file.status().message().empty(), "an error without a message");
    return 0;
  }
  const NgsimReadReport& report = file->report;
  int64_t rows = 0;
  for (size_t p = 0; p < file->recordings.size(); ++p) {
    const NgsimRecording& rec = file->recordings[p];
    fuzz::CheckRecording(rec);
    FUZZ_CHECK(p == 0 || file->recordings[p - 1].start_time_ms < rec.start_time_ms,
               "recordings not in start-time order");
    rows += static_cast<int64_t>(rec.rows.size());
  }
  FUZZ_CHECK(rows == report.rows_accepted, rows, " rows held, the report says ",
             report.rows_accepted);
  FUZZ_CHECK(
      report.rows_accepted + report.rows_rejected + report.rows_other_location <= report.data_lines,
      "more rows accounted for than data lines");
  FUZZ_CHECK(std::is_sorted(report.dropped_vehicles.begin(), report.dropped_vehicles.end()),
             "dropped vehicles not sorted");
  FUZZ_CHECK(report.problems.size() <= kMaxReportedProblems, "too many problems kept");
  FUZZ_CHECK(!options.strict || report.problems.empty(), "strict mode went on past a problem");
  return 0;
}
