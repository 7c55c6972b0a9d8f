#include "tests/tracks/synthetic_traffic.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <climits>
#include <filesystem>
#include <fstream>
#include <map>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace trajpred::testing {

SyntheticVehicle Straight(int32_t id, int lane, double y0, int32_t first, int32_t last,
                          double speed) {
  return {id,
          first,
          last,
          [lane](int32_t) { return lane; },
          [lane](int32_t) { return LaneCentre(lane); },
          [=](int32_t f) { return y0 + speed * (f - first); }};
}

SyntheticVehicle Changer(int32_t id, int from, int to, int32_t change, double y0, int32_t first,
                         int32_t last) {
  return {id,
          first,
          last,
          [=](int32_t f) { return f < change ? from : to; },
          [=](int32_t f) { return LaneCentre(f < change ? from : to); },
          [=](int32_t f) { return y0 + 4.0 * (f - first); }};
}

std::vector<SyntheticVehicle> Convoy(int32_t first_id, int lane_lo, int lane_hi, double y0,
                                     int count, double spacing, int32_t first, int32_t last) {
  std::vector<SyntheticVehicle> out;
  int32_t id = first_id;
  for (int lane = lane_lo; lane <= lane_hi; ++lane) {
    for (int k = 0; k < count; ++k)
      out.push_back(Straight(id++, lane, y0 + spacing * k, first, last));
  }
  return out;
}

std::vector<SyntheticVehicle> LaneChangeTraffic() {
  std::vector<SyntheticVehicle> vs = Convoy(1, 1, 4, 0, 20, 50, 0, 599);
  vs.push_back(Changer(500, 2, 3, 300, 120, 0, 599));
  return vs;
}

std::string Render(const std::vector<SyntheticVehicle>& vehicles, const RenderOptions& o) {
  // Preceding/Following of each (vehicle, frame): the next vehicle by y within the lane.
  std::map<std::pair<int32_t, int>, std::vector<std::pair<double, int32_t>>>
      lanes;  // (frame, lane)
  for (const SyntheticVehicle& v : vehicles) {
    for (int32_t f = v.first_frame; f <= v.last_frame; ++f)
      lanes[{f, v.lane(f)}].push_back({v.y(f), v.id});
  }
  std::map<std::pair<int32_t, int32_t>, std::pair<int32_t, int32_t>>
      around;  // (id, frame) → (prec, foll)
  for (auto& [key, in_lane] : lanes) {
    std::sort(in_lane.begin(), in_lane.end());
    for (size_t i = 0; i < in_lane.size(); ++i) {
      around[{in_lane[i].second, key.first}] = {i + 1 < in_lane.size() ? in_lane[i + 1].second : 0,
                                                i > 0 ? in_lane[i - 1].second : 0};
    }
  }
  const char* eol = o.crlf ? "\r\n" : "\n";
  std::string out;
  switch (o.shape) {
    case Shape::kText:
      break;
    case Shape::kPeriodCsv:
      absl::StrAppend(&out,
                      "Vehicle_ID,Frame_ID,Total_Frames,Global_Time,Local_X,Local_Y,Global_X,"
                      "Global_Y,v_Length,v_Width,v_Class,v_Vel,v_Acc,Lane_ID,Preceeding,Following,"
                      "Space_Hdwy,Time_Hdwy",
                      eol);
      break;
    case Shape::kCombinedCsv:
      absl::StrAppend(&out,
                      "Vehicle_ID,Frame_ID,Total_Frames,Global_Time,Local_X,Local_Y,Global_X,"
                      "Global_Y,v_length,v_Width,v_Class,v_Vel,v_Acc,Lane_ID,O_Zone,D_Zone,Int_ID,"
                      "Section_ID,Direction,Movement,Preceding,Following,Space_Headway,"
                      "Time_Headway,Location",
                      eol);
      break;
  }
  std::vector<const SyntheticVehicle*> sorted;
  for (const SyntheticVehicle& v : vehicles) sorted.push_back(&v);
  std::stable_sort(
      sorted.begin(), sorted.end(),
      [](const SyntheticVehicle* a, const SyntheticVehicle* b) { return a->id < b->id; });
  for (const SyntheticVehicle* v : sorted) {
    const int32_t total = v->last_frame - v->first_frame + 1;
    for (int32_t f = v->first_frame; f <= v->last_frame; ++f) {
      const int lane = v->lane(f);
      const double x = v->x(f), y = v->y(f);
      const auto [prec, foll] = around[{v->id, f}];
      const int64_t time = o.start_time_ms + 100 * int64_t{f};
      const double gx = 6451000 + x, gy = 1873000 + y;
      switch (o.shape) {
        case Shape::kText:
          absl::StrAppendFormat(
              &out,
              "%6d %6d %5d %d %8.3f %9.3f %12.3f %12.3f %5.1f %4.1f %d %6.2f %6.2f "
              "%2d %5d %5d %7.2f %6.2f%s",
              v->id, f, total, time, x, y, gx, gy, 15.0, 6.0, 2, 40.0, 0.0, lane, prec, foll, 50.0,
              1.25, eol);
          break;
        case Shape::kPeriodCsv:
          absl::StrAppendFormat(&out,
                                "%d,%d,%d,%d,%.3f,%.3f,%.3f,%.3f,15,6,2,40,0,%d,%d,%d,50,1.25%s",
                                v->id, f, total, time, x, y, gx, gy, lane, prec, foll, eol);
          break;
        case Shape::kCombinedCsv:
          absl::StrAppendFormat(
              &out,
              "%d,%d,%d,%d,%.3f,%.3f,%.3f,%.3f,15,6,2,40,0,%d,101,201,0,0,2,1,%d,%"
              "d,50,1.25,%s%s",
              v->id, f, total, time, x, y, gx, gy, lane, prec, foll, o.location, eol);
          break;
      }
    }
  }
  return out;
}

TrackFile ParseOrDie(const std::string& text, const NgsimReadOptions& options) {
  absl::StatusOr<TrackFile> file = ParseNgsim("synthetic.csv", text, options);
  EXPECT_TRUE(file.ok()) << file.status();
  return file.ok() ? *std::move(file) : TrackFile{};
}

std::string RenderFcd(const std::vector<SyntheticVehicle>& vehicles, double median_y_m) {
  int32_t first = INT32_MAX, last = INT32_MIN;
  for (const SyntheticVehicle& v : vehicles) {
    first = std::min(first, v.first_frame);
    last = std::max(last, v.last_frame);
  }
  std::string xml =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<!-- generated by a test -->\n"
      "<fcd-export xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\">\n";
  for (int32_t f = first; f <= last; ++f) {
    absl::StrAppendFormat(&xml, "    <timestep time=\"%d.%d0\">\n", f / 10, f % 10);
    for (const SyntheticVehicle& v : vehicles) {
      if (f < v.first_frame || f > v.last_frame) continue;
      absl::StrAppendFormat(&xml,
                            "        <vehicle id=\"veh%d\" x=\"%.17g\" y=\"%.17g\" angle=\"90.00\" "
                            "type=\"DEFAULT_VEHTYPE\" speed=\"12.19\" pos=\"1.0\" lane=\"e_0\"/>\n",
                            v.id, v.y(f) * kMetresPerFoot, median_y_m - v.x(f) * kMetresPerFoot);
    }
    xml += "    </timestep>\n";
  }
  return xml + "</fcd-export>\n";
}

SumoFcdOptions SyntheticSumoLanes(double median_y_m) {
  SumoFcdOptions o;
  o.median_y_m = median_y_m;
  o.lane_width_m = kLaneWidthFt * kMetresPerFoot;
  return o;
}

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() / absl::StrCat(::getpid(), "_", name)).string();
}

std::string WriteTemp(const std::string& name, const std::string& bytes) {
  const std::string path = TempPath(name);
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}

}  // namespace trajpred::testing
