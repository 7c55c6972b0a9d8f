#include "client/scene_json.h"

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "model/core/scene_layout.h"
#include "util/file_io.h"

namespace trajpred::client {
namespace {

absl::StatusOr<trajpred::v1::Scene> SceneFromJson(const nlohmann::json& j,
                                                  const std::string& where) {
  const nlohmann::json* tracks = &j;
  if (j.is_object()) {
    if (!j.contains("tracks"))
      return absl::InvalidArgumentError(absl::StrCat(where, ": no \"tracks\""));
    tracks = &j["tracks"];
  }
  if (!tracks->is_array()) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": \"tracks\" is not an array"));
  }
  trajpred::v1::Scene scene;
  int slot = 0;
  for (const nlohmann::json& track : *tracks) {
    ++slot;
    if (!track.is_array()) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, " slot ", slot, ": not an array of points"));
    }
    trajpred::v1::Track* out = scene.add_tracks();
    int point = 0;
    for (const nlohmann::json& p : track) {
      if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number()) {
        return absl::InvalidArgumentError(
            absl::StrCat(where, " slot ", slot, " point ", point, ": not [x, y] in metres"));
      }
      trajpred::v1::Point* q = out->add_points();
      q->set_x(p[0].get<double>());
      q->set_y(p[1].get<double>());
      ++point;
    }
  }
  // Counts are left to the server, which names what is wrong in the same way.
  return scene;
}

}  // namespace

absl::StatusOr<std::vector<trajpred::v1::Scene>> ReadScenesJson(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileBytes(path, kMaxScenesJsonBytes);
  if (!text.ok()) return text.status();
  nlohmann::json j = nlohmann::json::parse(*text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return absl::InvalidArgumentError(absl::StrCat(path, ": not valid JSON"));
  std::vector<trajpred::v1::Scene> scenes;
  if (j.is_object() && j.contains("scenes")) {
    if (!j["scenes"].is_array()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": \"scenes\" is not an array"));
    }
    for (size_t i = 0; i < j["scenes"].size(); ++i) {
      absl::StatusOr<trajpred::v1::Scene> s =
          SceneFromJson(j["scenes"][i], absl::StrCat(path, ": scenes[", i, "]"));
      if (!s.ok()) return s.status();
      scenes.push_back(*std::move(s));
    }
    return scenes;
  }
  absl::StatusOr<trajpred::v1::Scene> s = SceneFromJson(j, path);
  if (!s.ok()) return s.status();
  scenes.push_back(*std::move(s));
  return scenes;
}

std::string SceneToJson(const trajpred::v1::Scene& scene) {
  std::string out = "{\"tracks\": [\n";
  for (int s = 0; s < scene.tracks_size(); ++s) {
    absl::StrAppend(&out, "  [");
    for (int t = 0; t < scene.tracks(s).points_size(); ++t) {
      const trajpred::v1::Point& p = scene.tracks(s).points(t);
      absl::StrAppend(&out, t ? ", " : "", "[", absl::SixDigits(p.x()), ", ",
                      absl::SixDigits(p.y()), "]");
    }
    absl::StrAppend(&out, "]", s + 1 < scene.tracks_size() ? "," : "", "\n");
  }
  absl::StrAppend(&out, "]}\n");
  return out;
}

}  // namespace trajpred::client
