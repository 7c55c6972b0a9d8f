// Scenes as JSON files, in metres in any fixed road frame (the wire's units, see the proto):
//   {"tracks": [[[x, y], … 16 points, oldest first], … 9 tracks in slot order]}
// and batches as {"scenes": [scene, …]}. Errors name the scene, slot and point.
#ifndef TRAJPRED_CLIENT_SCENE_JSON_H_
#define TRAJPRED_CLIENT_SCENE_JSON_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "trajpred/v1/trajpred.pb.h"

namespace trajpred::client {

// The most scenes a server takes in one call (--max_batch_scenes=65536), as SceneToJson writes
// them (about 3 KB each), fit in this.
inline constexpr int64_t kMaxScenesJsonBytes = int64_t{256} << 20;

// A file holding one scene, or a batch (then every scene is returned). A path that is not a
// regular file (a directory, a FIFO) or holds more than kMaxScenesJsonBytes is refused as
// ReadFileBytes refuses it, naming the path.
absl::StatusOr<std::vector<trajpred::v1::Scene>> ReadScenesJson(const std::string& path);

// The JSON form of a scene (the inverse of the reader).
std::string SceneToJson(const trajpred::v1::Scene& scene);

}  // namespace trajpred::client

#endif  // TRAJPRED_CLIENT_SCENE_JSON_H_
