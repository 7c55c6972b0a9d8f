// The SUMO FCD reader on arbitrary bytes, plain or gzip, through a path as in production (a memfd,
// since the reader streams from a file). The first byte chooses the options (bit 0 strict, bit 1
// lanes of 1 m with the median at y = 5 instead of SUMO's 3.2 m at 0); the row cap is lowered to
// 100,000 so that a gzip bomb of rows is refused within the run's memory. Whatever is accepted
// must hold the reader's promises: tracks sorted and gap-free at 100 ms, lanes from 1, every row
// accounted for in the report, a SUMO id for every vehicle number.
#include "model/tracks/sumo_fcd_reader.h"
#include "tests/fuzz/fuzz_util.h"
#include "tests/fuzz/recording_checks.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace trajpred;
  if (size == 0) return 0;
  SumoFcdOptions options;
  options.strict = (data[0] & 1) != 0;
  if ((data[0] & 2) != 0) {
    options.lane_width_m = 1;
    options.median_y_m = 5;
  }
  options.max_rows = 100'000;
  static fuzz::MemFile* file = new fuzz::MemFile();
  file->Write(fuzz::AsBytes(data + 1, size - 1));

  absl::StatusOr<SumoFcdFile> fcd = ReadSumoFcd(file->path(), options);
  if (!fcd.ok()) {
    FUZZ_CHECK(!fcd.status().message().empty(), "an error without a message");
    return 0;
  }
  fuzz::CheckRecordings(fcd->file, options.strict);
  const TrackReadReport& report = fcd->file.report;
  FUZZ_CHECK(fcd->file.recordings.size() <= 1, "FCD gives one recording at most");
  for (const Recording& rec : fcd->file.recordings) {
    for (const TrackRow& r : rec.rows) {
      FUZZ_CHECK(r.lane >= 1 && r.lane <= 99, "lane ", r.lane, " of vehicle ", r.vehicle_id);
      FUZZ_CHECK(r.x >= 0, "a lateral position beside the median: ", r.x);
      FUZZ_CHECK(static_cast<size_t>(r.vehicle_id) <= fcd->sumo_ids.size(), "vehicle ",
                 r.vehicle_id, " has no SUMO id");
    }
  }
  FUZZ_CHECK(report.rows_accepted + report.rows_rejected == report.data_lines,
             "rows accepted and rejected do not add up to the vehicle rows read");
  return 0;
}
