// The dataset file reader on arbitrary bytes. A file ends with the SHA-256 of the rest, which
// random bytes never match: when the first byte is odd the target appends the right checksum to
// the rest of the input, so the fuzzer reaches the header and the pieces. A dataset the reader
// accepts must be one the writer accepts, and read back the same.
#include <cstring>

#include "model/dataset/dataset_file.h"
#include "model/weights/sha256.h"
#include "tests/fuzz/fuzz_util.h"

namespace trajpred {
namespace {

bool SamePieces(const Dataset& a, const Dataset& b) {
  if (a.pieces.size() != b.pieces.size() || a.scenes != b.scenes || a.futures != b.futures) {
    return false;
  }
  for (size_t i = 0; i < a.pieces.size(); ++i) {
    const PieceInfo& p = a.pieces[i];
    const PieceInfo& q = b.pieces[i];
    if (p.source != q.source || p.period != q.period || p.vehicle_id != q.vehicle_id ||
        p.frame != q.frame || p.lane_change_frame != q.lane_change_frame || p.split != q.split ||
        std::memcmp(p.neighbour_ids, q.neighbour_ids, sizeof p.neighbour_ids) != 0) {
      return false;
    }
  }
  return true;
}

}  // namespace
}  // namespace trajpred

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace trajpred;
  if (size == 0) return 0;
  std::string file(fuzz::AsBytes(data + 1, size - 1));
  if ((data[0] & 1) != 0) file += Sha256Hex(file);

  absl::StatusOr<Dataset> dataset = ParseDataset(file);
  if (!dataset.ok()) {
    FUZZ_CHECK(!dataset.status().message().empty(), "an error without a message");
    return 0;
  }
  absl::StatusOr<std::string> written = SerializeDataset(*dataset);
  FUZZ_CHECK(written.ok(),
             "the writer refuses what the reader accepted: ", written.status().ToString());
  absl::StatusOr<Dataset> again = ParseDataset(*written);
  FUZZ_CHECK(again.ok(), "the writer's file is refused: ", again.status().ToString());
  FUZZ_CHECK(SamePieces(*dataset, *again), "the pieces changed in the round trip");
  FUZZ_CHECK(again->options == dataset->options, "the options changed in the round trip");
  FUZZ_CHECK(again->sources.size() == dataset->sources.size(), "sources changed");
  return 0;
}
