// The NGSIM reader on arbitrary bytes: any of its three shapes, plain or gzip. The first byte
// chooses the options (bit 0 strict, bit 1 the location "us-80" instead of "us-101"); the rest is
// the file. The gzip cap is lowered to 1 MiB so that a bomb is refused within the run's memory.
// Whatever is accepted must hold the reader's promises: tracks sorted and gap-free at 100 ms,
// rows accounted for in the report.
#include "model/tracks/ngsim_reader.h"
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

  absl::StatusOr<TrackFile> file = ParseNgsim("fuzz.csv", bytes, options);
  if (!file.ok()) {
    FUZZ_CHECK(!file.status().message().empty(), "an error without a message");
    return 0;
  }
  fuzz::CheckRecordings(*file, options.strict);
  const TrackReadReport& report = file->report;
  FUZZ_CHECK(
      report.rows_accepted + report.rows_rejected + report.rows_other_location <= report.data_lines,
      "more rows accounted for than data lines");
  return 0;
}
