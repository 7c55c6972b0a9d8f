#include "model/ngsim/sumo_fcd_reader.h"

#include <expat.h>
#include <zlib.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "model/weights/sha256.h"
#include "util/file_io.h"

namespace trajpred {
namespace {

constexpr double kFeetPerMetre = 1.0 / 0.3048;
constexpr int64_t kFrameMs = 100;
constexpr int32_t kMaxLane = 99;
constexpr size_t kChunkBytes = 1 << 20;

absl::string_view Shown(absl::string_view value) {
  return value.size() > 40 ? value.substr(0, 40) : value;
}

// The parse as expat drives it: handlers cannot return a status, so the first error is kept
// here and the parser stopped.
class FcdParse {
 public:
  FcdParse(const std::string& name, const SumoFcdOptions& options)
      : name_(name), options_(options), parser_(XML_ParserCreate(nullptr)) {
    XML_SetUserData(parser_, this);
    XML_SetElementHandler(parser_, &FcdParse::OnStart, &FcdParse::OnEnd);
    report_.shape = NgsimShape::kSumoFcd;
  }
  ~FcdParse() { XML_ParserFree(parser_); }
  FcdParse(const FcdParse&) = delete;
  FcdParse& operator=(const FcdParse&) = delete;

  absl::Status Feed(absl::string_view xml, bool last) {
    if (xml.size() > static_cast<size_t>(std::numeric_limits<int>::max())) {
      return absl::InternalError("XML piece too large");
    }
    if (XML_Parse(parser_, xml.data(), static_cast<int>(xml.size()), last ? 1 : 0) !=
        XML_STATUS_OK) {
      if (!status_.ok()) return status_;
      return absl::InvalidArgumentError(absl::StrCat(
          name_, ":", XML_GetCurrentLineNumber(parser_),
          ": not a SUMO FCD file: XML error: ", XML_ErrorString(XML_GetErrorCode(parser_))));
    }
    if (last && !root_seen_) {
      return absl::InvalidArgumentError(absl::StrCat(name_, ": no <fcd-export> element"));
    }
    return status_;
  }

  SumoFcdFile Finish() {
    SumoFcdFile out;
    out.timesteps = timesteps_;
    NgsimRecording recording;
    for (size_t v = 0; v < tracks_.size(); ++v) {
      std::vector<NgsimRow>& rows = tracks_[v];
      if (tainted_[v] || rows.empty()) continue;
      recording.tracks.push_back(
          {static_cast<int32_t>(v + 1), rows.front().frame, recording.rows.size(), rows.size()});
      recording.rows.insert(recording.rows.end(), rows.begin(), rows.end());
      std::vector<NgsimRow>().swap(rows);
    }
    for (size_t v = 0; v < tainted_.size(); ++v) {
      if (tainted_[v]) report_.dropped_vehicles.push_back(static_cast<int32_t>(v + 1));
    }
    report_.tracks_dropped = static_cast<int64_t>(report_.dropped_vehicles.size());
    report_.rows_accepted = static_cast<int64_t>(recording.rows.size());
    if (!recording.tracks.empty()) out.file.recordings.push_back(std::move(recording));
    out.file.name = name_;
    out.file.report = std::move(report_);
    out.sumo_ids = std::move(sumo_ids_);
    return out;
  }

 private:
  static void OnStart(void* self, const XML_Char* element, const XML_Char** attributes) {
    static_cast<FcdParse*>(self)->Start(element, attributes);
  }
  static void OnEnd(void* self, const XML_Char* element) {
    static_cast<FcdParse*>(self)->End(element);
  }

  uint32_t Line() const { return static_cast<uint32_t>(XML_GetCurrentLineNumber(parser_)); }

  void Fail(absl::Status status) {
    if (status_.ok()) status_ = std::move(status);
    XML_StopParser(parser_, XML_FALSE);
  }
  void FailAt(absl::string_view what) {
    Fail(absl::InvalidArgumentError(absl::StrCat(name_, ":", Line(), ": ", what)));
  }

  static const char* Attribute(const XML_Char** attributes, const char* name) {
    for (; attributes[0] != nullptr; attributes += 2) {
      if (std::strcmp(attributes[0], name) == 0) return attributes[1];
    }
    return nullptr;
  }

  void Start(const char* element, const XML_Char** attributes) {
    ++depth_;
    if (depth_ == 1) {
      if (std::strcmp(element, "fcd-export") != 0) {
        FailAt(absl::StrCat("not a SUMO FCD file: the root element is <", Shown(element),
                            ">, not <fcd-export>"));
      }
      root_seen_ = true;
      return;
    }
    if (depth_ == 2 && std::strcmp(element, "timestep") == 0) {
      StartTimestep(Attribute(attributes, "time"));
    } else if (depth_ == 3 && in_timestep_ && std::strcmp(element, "vehicle") == 0) {
      Vehicle(attributes);
    }
    // Persons, containers and elements of later SUMO versions carry no vehicle track.
  }

  void End(const char* element) {
    if (depth_ == 2 && std::strcmp(element, "timestep") == 0) in_timestep_ = false;
    --depth_;
  }

  void StartTimestep(const char* time_text) {
    double time = 0;
    if (time_text == nullptr || !absl::SimpleAtod(time_text, &time) || !std::isfinite(time) ||
        time < 0 || time * 10 > std::numeric_limits<int32_t>::max() - 1) {
      FailAt(absl::StrCat("timestep time '", Shown(time_text ? time_text : ""),
                          "' is not a time in seconds >= 0"));
      return;
    }
    const double tenths = time * 10;
    const int64_t frame = std::llround(tenths);
    if (std::abs(tenths - static_cast<double>(frame)) > 1e-3) {
      FailAt(absl::StrCat("timestep ", time_text,
                          " s is not a multiple of 0.1 s: run SUMO with --step-length 0.1"));
      return;
    }
    if (timesteps_ > 0 && frame != frame_ + 1) {
      FailAt(absl::StrCat("timestep ", time_text, " s follows ", frame_ / 10, ".", frame_ % 10,
                          " s: every 0.1 s step is needed (SUMO --step-length 0.1, no "
                          "--fcd-output.period)"));
      return;
    }
    frame_ = frame;
    ++timesteps_;
    in_timestep_ = true;
  }

  // The problem of vehicle `v` (0-based) drops its track; in strict mode it is the error.
  void Problem(size_t v, const char* kind, absl::string_view what) {
    const std::string message = absl::StrCat(name_, ":", Line(), ": ", what);
    if (options_.strict) {
      Fail(absl::InvalidArgumentError(message));
      return;
    }
    ++report_.problem_counts[kind];
    if (report_.problems.size() < kMaxReportedProblems) report_.problems.push_back(message);
    if (!tainted_[v]) {
      tainted_[v] = 1;
      report_.rows_rejected += static_cast<int64_t>(tracks_[v].size());
      std::vector<NgsimRow>().swap(tracks_[v]);
    }
  }

  void Vehicle(const XML_Char** attributes) {
    ++report_.data_lines;
    if (++rows_ > options_.max_rows) {
      Fail(absl::ResourceExhaustedError(absl::StrCat(
          name_, ":", Line(), ": more than ", options_.max_rows, " vehicle rows, the limit")));
      return;
    }
    const char* id = Attribute(attributes, "id");
    if (id == nullptr) {
      FailAt("a <vehicle> without an id");
      return;
    }
    auto [it, added] = ids_.try_emplace(id, static_cast<int32_t>(sumo_ids_.size()));
    if (added) {
      if (sumo_ids_.size() >= static_cast<size_t>(std::numeric_limits<int32_t>::max() - 1)) {
        FailAt("more vehicles than int32 ids");
        return;
      }
      sumo_ids_.emplace_back(id);
      tracks_.emplace_back();
      tainted_.push_back(0);
    }
    const size_t v = static_cast<size_t>(it->second);
    const int32_t number = static_cast<int32_t>(v + 1);
    if (tainted_[v]) {
      ++report_.rows_rejected;
      return;
    }
    const std::string who = absl::StrCat("vehicle '", Shown(id), "' (", number, ")");
    double xy[2];
    const char* names[2] = {"x", "y"};
    for (int k = 0; k < 2; ++k) {
      const char* text = Attribute(attributes, names[k]);
      if (text == nullptr || !absl::SimpleAtod(text, &xy[k]) || !std::isfinite(xy[k])) {
        ++report_.rows_rejected;
        Problem(v, "bad_field",
                absl::StrCat(who, ": ", names[k], " '", Shown(text ? text : ""),
                             "' is not a finite number"));
        return;
      }
    }
    const double lateral_m = options_.median_y_m - xy[1];
    const double lane = std::floor(lateral_m / options_.lane_width_m) + 1;
    if (!(lateral_m >= 0) || lane > kMaxLane) {
      ++report_.rows_rejected;
      Problem(v, "off_corridor",
              absl::StrCat(who, " at y = ", xy[1], " m is outside the corridor (median at y = ",
                           options_.median_y_m, " m, lanes at lower y, at most ", kMaxLane, ")"));
      return;
    }
    std::vector<NgsimRow>& track = tracks_[v];
    if (!track.empty() && track.back().frame == frame_) {
      ++report_.rows_rejected;
      Problem(
          v, "repeated_row",
          absl::StrCat(who, " appears twice in one timestep, first at line ", track.back().line));
      return;
    }
    if (!track.empty() && track.back().frame != frame_ - 1) {
      ++report_.rows_rejected;
      Problem(v, "track_gap",
              absl::StrCat("gap in the track of ", who, ": frame ", track.back().frame, " (line ",
                           track.back().line, ") is followed by frame ", frame_));
      return;
    }
    NgsimRow row;
    row.vehicle_id = number;
    row.frame = static_cast<int32_t>(frame_);
    row.lane = static_cast<int32_t>(lane);
    row.line = Line();
    row.global_time_ms = frame_ * kFrameMs;
    row.x = lateral_m * kFeetPerMetre;
    row.y = xy[0] * kFeetPerMetre;
    track.push_back(row);
  }

  const std::string& name_;
  const SumoFcdOptions& options_;
  XML_Parser parser_;
  absl::Status status_;
  NgsimReadReport report_;
  int depth_ = 0;
  bool root_seen_ = false;
  bool in_timestep_ = false;
  int64_t frame_ = -1;
  int64_t timesteps_ = 0;
  int64_t rows_ = 0;
  absl::flat_hash_map<std::string, int32_t> ids_;
  std::vector<std::string> sumo_ids_;
  std::vector<std::vector<NgsimRow>> tracks_;  // by vehicle number − 1
  std::vector<char> tainted_;
};

// Gzip members inflated piece by piece into the parse; plain XML passes through.
class Inflater {
 public:
  explicit Inflater(const std::string& name) : name_(name) {}
  ~Inflater() {
    if (active_) inflateEnd(&stream_);
  }
  Inflater(const Inflater&) = delete;
  Inflater& operator=(const Inflater&) = delete;

  absl::Status Feed(absl::string_view bytes, FcdParse* parse) {
    if (!decided_) {
      decided_ = true;
      gzip_ = bytes.size() >= 2 && static_cast<unsigned char>(bytes[0]) == 0x1f &&
              static_cast<unsigned char>(bytes[1]) == 0x8b;
      if (gzip_) {
        std::memset(&stream_, 0, sizeof(stream_));
        if (inflateInit2(&stream_, 16 + MAX_WBITS) != Z_OK) {
          return absl::InternalError("zlib inflateInit2 failed");
        }
        active_ = true;
      }
    }
    if (!gzip_) return parse->Feed(bytes, false);
    stream_.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(bytes.data()));
    stream_.avail_in = static_cast<uInt>(bytes.size());
    while (stream_.avail_in > 0) {
      if (member_done_) {
        // Another gzip member follows the one that ended.
        inflateReset(&stream_);
        member_done_ = false;
      }
      stream_.next_out = reinterpret_cast<Bytef*>(out_);
      stream_.avail_out = sizeof(out_);
      const int rc = inflate(&stream_, Z_NO_FLUSH);
      if (rc != Z_OK && rc != Z_STREAM_END && rc != Z_BUF_ERROR) {
        return absl::InvalidArgumentError(
            absl::StrCat(name_, ": corrupt gzip data (", stream_.msg ? stream_.msg : "zlib", ")"));
      }
      const size_t produced = sizeof(out_) - stream_.avail_out;
      if (produced > 0) {
        if (absl::Status s = parse->Feed(absl::string_view(out_, produced), false); !s.ok()) {
          return s;
        }
      }
      if (rc == Z_STREAM_END) member_done_ = true;
      if (rc == Z_BUF_ERROR && produced == 0) break;
    }
    return absl::OkStatus();
  }

  absl::Status Finish(FcdParse* parse) {
    if (gzip_ && !member_done_) {
      return absl::InvalidArgumentError(absl::StrCat(name_, ": truncated gzip data"));
    }
    return parse->Feed({}, true);
  }

 private:
  const std::string& name_;
  bool decided_ = false;
  bool gzip_ = false;
  bool active_ = false;
  bool member_done_ = false;
  z_stream stream_;
  char out_[1 << 16];
};

}  // namespace

absl::StatusOr<SumoFcdFile> ReadSumoFcd(const std::string& path, const SumoFcdOptions& options) {
  if (!(options.lane_width_m > 0) || !std::isfinite(options.lane_width_m) ||
      !std::isfinite(options.median_y_m)) {
    return absl::InvalidArgumentError("the SUMO lane width must be > 0 and the median y finite");
  }
  FcdParse parse(path, options);
  Inflater inflater(path);
  Sha256Hasher sha;
  absl::Status status = ReadFileInChunks(path, kChunkBytes, [&](absl::string_view bytes) {
    sha.Update(bytes);
    return inflater.Feed(bytes, &parse);
  });
  if (status.ok()) status = inflater.Finish(&parse);
  if (!status.ok()) return status;
  SumoFcdFile out = parse.Finish();
  out.sha256 = sha.HexDigest();
  return out;
}

}  // namespace trajpred
