// The dataset file: this module is its only writer and reader. `trajpred dataset` and `trajpred
// merge` write it, the trainer, the evaluator and the other commands read it, all through here.
//
// Layout (version 2, little-endian):
//   "TRAJPDS\n"  8 bytes magic
//   u32 version, u32 zero
//   u64 header length, then the JSON header: counts (pieces, train, test), tensor sizes
//       (scene_floats 288, future_floats 20), sources (path, sha256), options (how it was
//       built), pieces_sha256 (the dataset's identity, DatasetSha256 of provenance.h)
//   pieces × 17 i32: source, period, vehicle_id, frame, lane_change_frame, split, 9 slot ids,
//   slot mask, the ego's lane
//   pieces × 288 f32 scenes, then pieces × 20 f32 futures (the layout of docs/MODEL.md,
//   ego-centred feet)
//   64 bytes: SHA-256 (lowercase hex) of everything before it
// Version 1, still read, has 15 i32 per piece (no slot mask, no lane): its pieces are complete
// and their lane unknown (0).
//
// The reader trusts nothing: lengths, counts, the checksum, every piece's source index, split
// and slot mask (the ego present, no bit beyond the nine slots, no vehicle-less slot present),
// the train/test counts and the finiteness of every float are checked, and a truncated or
// corrupt file yields an error naming what is wrong, never a crash.
#ifndef TRAJPRED_MODEL_DATASET_DATASET_FILE_H_
#define TRAJPRED_MODEL_DATASET_DATASET_FILE_H_

#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "model/dataset/dataset.h"

namespace trajpred {

inline constexpr uint32_t kDatasetFileVersion = 2;  // the version written

// Fails on an inconsistent Dataset (sizes of scenes/futures not matching the pieces, a source
// index out of range, a slot mask that does not fit its piece, a non-finite value).
absl::StatusOr<std::string> SerializeDataset(const Dataset& dataset);
// The bytes of the dataset's identity (DatasetSha256): the piece records as version 1 wrote
// them, scenes and futures, followed by the slot masks (u16 each) only when some piece has an
// empty slot, so that a complete dataset keeps the identity it had before masks existed. The
// ego's lane is not part of it: it is the source's, like the paths.
std::string SerializePieces(const Dataset& dataset);
absl::StatusOr<Dataset> ParseDataset(absl::string_view bytes);

// Writes atomically (temporary file + rename), after the checks of SerializeDataset.
absl::Status WriteDatasetFile(const std::string& path, const Dataset& dataset);
// Errors name the path.
absl::StatusOr<Dataset> ReadDatasetFile(const std::string& path);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_DATASET_DATASET_FILE_H_
