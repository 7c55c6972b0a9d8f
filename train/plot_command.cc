// `trajpred plot`: figures like the paper's Figures 2–4 as SVG written directly: one lane
// changer of the test pieces before, during and after its change (phases as in
// model/training/evaluation.h), with the nine histories, the ground truth and each model's
// prediction.
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <tuple>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "model/core/predictor.h"
#include "model/dataset/dataset_file.h"
#include "model/training/evaluation.h"
#include "model/weights/model_file.h"
#include "train/commands.h"
#include "train/in_sample.h"
#include "train/shared_flags.h"
#include "util/file_io.h"

ABSL_FLAG(std::string, out_dir, ".",
          "directory for fig_before.svg, fig_during.svg, fig_after.svg (created if missing)");
ABSL_FLAG(int32_t, vehicle, 0,
          "ego vehicle id to draw (default 0: the first test ego seen in all three phases)");

namespace trajpred {
namespace {

constexpr char kName[] = "plot";

struct Model {
  std::string name;
  std::string file;
  std::shared_ptr<const Predictor> predictor;
  std::map<std::string, std::string> metadata;
};

const char* ColourOf(const std::string& model) {
  if (model == "cnn_lstm") return "#d62728";
  if (model == "vanilla_lstm") return "#2ca02c";
  if (model == "fc_lstm") return "#ff7f0e";
  if (model == "interaction_only") return "#9467bd";
  return "#8c564b";
}

// Frames after the change the figure of each phase aims at (the nearest piece is drawn).
constexpr int kPhaseTarget[kPhases] = {-70, -10, 50};

// One figure. x (lateral) is drawn downwards, so that lanes appear as a driver sees them on a
// map with traffic going right: left lanes at the top.
std::string Figure(const Dataset& data, size_t piece, Phase phase, const std::vector<Model>& models,
                   const std::vector<std::vector<float>>& predictions) {
  const float* scene = data.scene(piece);
  const float* truth = data.future(piece);
  double ymin = 0, ymax = 0, xmin = -14, xmax = 14;
  auto extend = [&](double x, double y) {
    ymin = std::min(ymin, y), ymax = std::max(ymax, y);
    xmin = std::min(xmin, x), xmax = std::max(xmax, x);
  };
  for (size_t i = 0; i < kSceneFloats; i += 2) extend(scene[i], scene[i + 1]);
  for (size_t i = 0; i < kFutureFloats; i += 2) extend(truth[i], truth[i + 1]);
  for (const auto& p : predictions) {
    for (size_t i = 0; i < kFutureFloats; i += 2) extend(p[i], p[i + 1]);
  }
  ymin = std::floor(ymin / 50 - 0.2) * 50, ymax = std::ceil(ymax / 50 + 0.2) * 50;
  xmin = std::floor(xmin / 6 - 0.3) * 6, xmax = std::ceil(xmax / 6 + 0.3) * 6;
  const double w = 1200, h = 420, left = 70, right = 240, top = 50, bottom = 60;
  auto sx = [&](double y) { return left + (y - ymin) / (ymax - ymin) * (w - left - right); };
  auto sy = [&](double x) { return top + (x - xmin) / (xmax - xmin) * (h - top - bottom); };
  std::string svg = absl::StrFormat(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.0f\" height=\"%.0f\" "
      "font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%%\" height=\"100%%\" "
      "fill=\"white\"/>\n",
      w, h);
  const PieceInfo& info = data.pieces[piece];
  absl::StrAppendFormat(
      &svg,
      "<text x=\"%.0f\" y=\"22\" font-size=\"15\">%s the lane change: vehicle %d, "
      "frame t = %d, lane change at frame %d (t − change = %+.1f s)</text>\n",
      left,
      phase == Phase::kBefore   ? "Before"
      : phase == Phase::kDuring ? "During"
                                : "After",
      info.vehicle_id, info.frame, info.lane_change_frame,
      (info.frame - info.lane_change_frame) / 10.0);
  for (double y = ymin; y <= ymax + 1e-9; y += 50) {
    absl::StrAppendFormat(&svg,
                          "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#ddd\"/>"
                          "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\">%.0f</text>\n",
                          sx(y), top, sx(y), h - bottom, sx(y), h - bottom + 16, y);
  }
  for (double x = xmin; x <= xmax + 1e-9; x += 6) {
    absl::StrAppendFormat(&svg,
                          "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#ddd\"/>"
                          "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"end\">%.0f</text>\n",
                          left, sy(x), w - right, sy(x), left - 6, sy(x) + 4, x);
  }
  absl::StrAppendFormat(&svg,
                        "<text x=\"%.1f\" y=\"%.1f\" text-anchor=\"middle\">longitudinal y (ft), "
                        "ego-centred; travel to the right</text>\n"
                        "<text transform=\"translate(18 %.1f) rotate(-90)\" text-anchor=\"middle\">"
                        "lateral x (ft), down = right lanes</text>\n",
                        (left + w - right) / 2, h - 18, (top + h - bottom) / 2);
  auto polyline = [&](const std::vector<std::pair<double, double>>& pts, const char* colour,
                      double width, const char* dash) {
    std::string p;
    for (const auto& [x, y] : pts) absl::StrAppendFormat(&p, "%.1f,%.1f ", sx(y), sy(x));
    absl::StrAppendFormat(
        &svg,
        "<polyline points=\"%s\" fill=\"none\" stroke=\"%s\" stroke-width=\"%.1f\" "
        "stroke-dasharray=\"%s\"/>\n",
        p, colour, width, dash);
    for (const auto& [x, y] : pts) {
      absl::StrAppendFormat(&svg, "<circle cx=\"%.1f\" cy=\"%.1f\" r=\"%.1f\" fill=\"%s\"/>\n",
                            sx(y), sy(x), width, colour);
    }
  };
  for (int slot = 0; slot < kSlots; ++slot) {
    std::vector<std::pair<double, double>> pts;
    for (int t = 0; t < kHistoryPoints; ++t) {
      pts.push_back({scene[SceneIndex(slot, t, 0)], scene[SceneIndex(slot, t, 1)]});
    }
    const bool ego = slot == kEgoSlot;
    polyline(pts, ego ? "#1f77b4" : "#888", ego ? 2.5 : 1.5, "none");
    absl::StrAppendFormat(&svg,
                          "<text x=\"%.1f\" y=\"%.1f\" fill=\"#555\" font-size=\"10\">%d</text>\n",
                          sx(pts.back().second) + 4, sy(pts.back().first) - 4, slot + 1);
  }
  auto future_points = [](const float* f) {
    std::vector<std::pair<double, double>> pts = {{0.0, 0.0}};
    for (int k = 0; k < kFuturePoints; ++k)
      pts.push_back({f[FutureIndex(k, 0)], f[FutureIndex(k, 1)]});
    return pts;
  };
  polyline(future_points(truth), "black", 2.5, "none");
  for (size_t m = 0; m < models.size(); ++m) {
    polyline(future_points(predictions[m].data()), ColourOf(models[m].name), 2, "6,3");
  }
  // Legend.
  std::vector<std::pair<std::string, const char*>> legend = {
      {"histories (slot number at t)", "#888"},
      {"ego history", "#1f77b4"},
      {"ground truth", "black"}};
  for (const Model& m : models) legend.push_back({m.name, ColourOf(m.name)});
  double lx = w - right + 20, ly = top + 10;
  absl::StrAppendFormat(&svg,
                        "<rect x=\"%.1f\" y=\"%.1f\" width=\"200\" height=\"%.1f\" fill=\"white\" "
                        "stroke=\"#aaa\"/>\n",
                        lx - 6, ly - 6, 18.0 * legend.size() + 6);
  for (const auto& [label, colour] : legend) {
    absl::StrAppendFormat(&svg,
                          "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"%s\" "
                          "stroke-width=\"3\"/><text x=\"%.1f\" y=\"%.1f\">%s</text>\n",
                          lx, ly + 6, lx + 24, ly + 6, colour, lx + 30, ly + 10, label);
    ly += 18;
  }
  svg += "</svg>\n";
  return svg;
}

int Run(const std::vector<std::string>& args) {
  if (int code; StrayArgument(kName, args, &code)) return code;
  const std::string dataset_path = absl::GetFlag(FLAGS_dataset);
  if (dataset_path.empty()) return CommandUsageError(kName, "--dataset is required");
  const int32_t vehicle = absl::GetFlag(FLAGS_vehicle);
  if (vehicle < 0) {
    return CommandUsageError(kName, absl::StrCat("--vehicle must be 0 or more, got ", vehicle));
  }
  const std::optional<int> wanted = vehicle > 0 ? std::optional<int>(vehicle) : std::nullopt;
  const std::string dir = absl::GetFlag(FLAGS_out_dir);
  if (dir.empty()) return CommandUsageError(kName, "--out_dir is empty");
  auto fail = [](const absl::Status& s) { return CommandFailure(kName, s.message()); };
  absl::StatusOr<Dataset> data = ReadDatasetFile(dataset_path);
  if (!data.ok()) return fail(data.status());
  std::vector<Model> models;
  for (const std::string& file : absl::GetFlag(FLAGS_weights)) {
    absl::StatusOr<LoadedModel> m = LoadModelFile(file);
    if (!m.ok()) return fail(m.status());
    models.push_back(
        {std::string(ArchitectureName(m->architecture)), file, m->predictor, m->metadata});
  }

  // Test pieces of each lane-changing ego, by phase: (source, period, vehicle) → pieces.
  std::map<std::tuple<uint32_t, int, int>, std::array<std::vector<size_t>, kPhases>> egos;
  std::vector<std::tuple<uint32_t, int, int>> seen;
  for (size_t i : PiecesOf(*data, Split::kTest)) {
    const PieceInfo& p = data->pieces[i];
    const std::optional<Phase> phase = PhaseOf(p);
    if (!phase || (wanted && p.vehicle_id != *wanted)) continue;
    const auto key = std::make_tuple(p.source, p.period, p.vehicle_id);
    if (!egos.count(key)) seen.push_back(key);
    egos[key][static_cast<int>(*phase)].push_back(i);
  }
  const std::array<std::vector<size_t>, kPhases>* chosen = nullptr;
  for (const auto& key : seen) {
    const auto& phases = egos[key];
    if (!phases[0].empty() && !phases[1].empty() && !phases[2].empty()) {
      chosen = &phases;
      break;
    }
  }
  if (chosen == nullptr) {
    return fail(absl::NotFoundError(absl::StrCat(
        "no ", wanted ? absl::StrCat("test pieces of vehicle ", *wanted) : "lane-changing test ego",
        " with pieces before, during and after its change (a dataset of --egos lane-change is "
        "needed)")));
  }
  std::vector<size_t> drawn;
  for (const std::vector<size_t>& pieces : *chosen)
    drawn.insert(drawn.end(), pieces.begin(), pieces.end());
  for (const Model& m : models) {
    absl::StatusOr<std::optional<size_t>> in_sample = CountInSample(m.metadata, *data, drawn);
    if (!in_sample.ok()) return fail(in_sample.status());
    const std::string message = InSampleMessage(
        m.file, *in_sample, drawn.size(),
        absl::StrCat("pieces of the plotted vehicle ", data->pieces[drawn.front()].vehicle_id));
    if (!message.empty()) std::fprintf(stderr, "trajpred plot: %s", message.c_str());
  }
  if (std::error_code error; !std::filesystem::create_directories(dir, error) && error) {
    return fail(absl::InternalError(
        absl::StrCat("--out_dir: cannot create '", dir, "': ", error.message())));
  }
  for (int ph = 0; ph < kPhases; ++ph) {
    size_t best = (*chosen)[ph].front();
    for (size_t i : (*chosen)[ph]) {
      const PieceInfo& p = data->pieces[i];
      const PieceInfo& b = data->pieces[best];
      if (std::abs(p.frame - p.lane_change_frame - kPhaseTarget[ph]) <
          std::abs(b.frame - b.lane_change_frame - kPhaseTarget[ph])) {
        best = i;
      }
    }
    std::vector<std::vector<float>> predictions;
    for (const Model& m : models) {
      std::vector<float> f(kFutureFloats);
      const SlotMask mask = data->pieces[best].slots;
      if (absl::Status s =
              m.predictor->Predict(absl::MakeConstSpan(data->scene(best), kSceneFloats),
                                   absl::MakeConstSpan(&mask, 1), absl::MakeSpan(f));
          !s.ok()) {
        return fail(s);
      }
      predictions.push_back(std::move(f));
    }
    const std::string path = absl::StrCat(dir, "/fig_", PhaseName(static_cast<Phase>(ph)), ".svg");
    if (absl::Status s = WriteFileAtomically(
            path, Figure(*data, best, static_cast<Phase>(ph), models, predictions));
        !s.ok()) {
      return fail(s);
    }
    std::printf("wrote %s\n", path.c_str());
  }
  return 0;
}

}  // namespace

Command PlotCommand() {
  return {kName,
          "figures (SVG) of a lane change: histories, truth, each model's prediction",
          "usage: trajpred plot --dataset=FILE --weights=A.safetensors[,B...] [--out_dir=DIR]\n"
          "Draws one lane-changing test ego before, during and after its change, like the "
          "paper's Figures 2-4. Warns when the drawn vehicle is one a weights file was trained on "
          "(from its metadata).",
          {"dataset", "weights", "out_dir", "vehicle"},
          Run};
}

}  // namespace trajpred
