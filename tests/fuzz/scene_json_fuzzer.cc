// The client's scene JSON reader on arbitrary bytes, then each scene it returns through the
// wire codec (what `trajpred predict --scene` does offline). A scene the codec accepts must
// survive SceneToJson and the reader again with its shape intact.
#include "client/scene_json.h"
#include "model/core/scene_layout.h"
#include "proto/codec/scene_codec.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace trajpred;
  static fuzz::MemFile* const file = new fuzz::MemFile;
  file->Write(fuzz::AsBytes(data, size));
  absl::StatusOr<std::vector<v1::Scene>> scenes = client::ReadScenesJson(file->path());
  if (!scenes.ok()) {
    FUZZ_CHECK(!scenes.status().message().empty(), "an error without a message");
    return 0;
  }
  std::vector<float> encoded(kSceneFloats);
  for (const v1::Scene& scene : *scenes) {
    api::EgoOrigin origin;
    if (api::EncodeScene(scene, "scene", encoded.data(), &origin)) continue;
    file->Write(client::SceneToJson(scene));
    absl::StatusOr<std::vector<v1::Scene>> again = client::ReadScenesJson(file->path());
    FUZZ_CHECK(again.ok(),
               "SceneToJson wrote what the reader refuses: ", again.status().ToString());
    FUZZ_CHECK(again->size() == 1 && (*again)[0].tracks_size() == kSlots, "the scene's shape");
    for (int s = 0; s < kSlots; ++s) {
      FUZZ_CHECK((*again)[0].tracks(s).points_size() == kHistoryPoints, "slot ", s + 1, " points");
    }
  }
  return 0;
}
