#include "model/tracks/sumo_fcd_reader.h"

#include <expat.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>

#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "model/tracks/problem_log.h"
#include "model/weights/sha256.h"
#include "util/file_io.h"
#include "util/gzip.h"

namespace trajpred {
namespace {

constexpr double kFeetPerMetre = 1.0 / 0.3048;
constexpr int64_t kFrameMs = 100;
constexpr int32_t kMaxLane = 99;
constexpr size_t kChunkBytes = 1 << 20;
// FCD nests three levels (<fcd-export><timestep><vehicle|person|container/>); eight leave room
// for what later SUMO versions may add. Each open level costs expat ~140 bytes, so without a
// bound a few kilobytes of gzip of nested tags take gigabytes.
constexpr int kMaxDepth = 8;
// Expat 2.5.0 (Debian 12; reparse deferral came in 2.6) rescans an unfinished token from its
// start at every XML_Parse call, so a token of n bytes fed in pieces of p costs n²/p. The XML is
// therefore given to expat in whole pieces of kPieceBytes and no token may stay unfinished past
// kMaxTokenBytes: each byte is then scanned a few times at most. SUMO's tokens, <vehicle> tags
// the longest, are a few hundred bytes.
constexpr size_t kPieceBytes = 1 << 20;
constexpr int64_t kMaxTokenBytes = 1 << 20;

absl::string_view Shown(absl::string_view value) {
  return value.size() > 40 ? value.substr(0, 40) : value;
}

// The parse as expat drives it: handlers cannot return a status, so the first error is kept
// here and the parser stopped.
class FcdParse {
 public:
  FcdParse(const std::string& name, const SumoFcdOptions& options)
      : name_(name),
        options_(options),
        parser_(XML_ParserCreate(nullptr)),
        problems_(name, options.strict, &report_) {
    XML_SetUserData(parser_, this);
    XML_SetElementHandler(parser_, &FcdParse::OnStart, &FcdParse::OnEnd);
    XML_SetEntityDeclHandler(parser_, &FcdParse::OnEntityDecl);
    piece_.reserve(kPieceBytes);
    report_.shape = TrackFileShape::kSumoFcd;
  }
  ~FcdParse() { XML_ParserFree(parser_); }
  FcdParse(const FcdParse&) = delete;
  FcdParse& operator=(const FcdParse&) = delete;

  // Parses `xml`, the next bytes of the file, as it fills pieces of kPieceBytes.
  absl::Status Feed(absl::string_view xml) {
    while (status_.ok() && !xml.empty()) {
      const size_t n = std::min(xml.size(), kPieceBytes - piece_.size());
      piece_.append(xml.data(), n);
      xml.remove_prefix(n);
      if (piece_.size() == kPieceBytes) Parse(/*last=*/false);
    }
    return status_;
  }

  // After the last Feed.
  absl::Status Close() {
    if (status_.ok()) Parse(/*last=*/true);
    if (status_.ok() && !root_seen_) {
      status_ = absl::InvalidArgumentError(absl::StrCat(name_, ": no <fcd-export> element"));
    }
    return status_;
  }

  SumoFcdFile Finish() {
    SumoFcdFile out;
    out.timesteps = timesteps_;
    Recording recording;
    for (size_t v = 0; v < tracks_.size(); ++v) {
      std::vector<TrackRow>& rows = tracks_[v];
      if (tainted_[v] || rows.empty()) continue;
      recording.tracks.push_back(
          {static_cast<int32_t>(v + 1), rows.front().frame, recording.rows.size(), rows.size()});
      recording.rows.insert(recording.rows.end(), rows.begin(), rows.end());
      std::vector<TrackRow>().swap(rows);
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
  // FCD declares no entities; a chain of them, each naming the next, overflows expat 2.5.0's
  // stack (it expands them recursively), and refusing them all ends entity bombs too.
  static void OnEntityDecl(void* self, const XML_Char*, int, const XML_Char*, int, const XML_Char*,
                           const XML_Char*, const XML_Char*, const XML_Char*) {
    static_cast<FcdParse*>(self)->FailAt(
        "not a SUMO FCD file: it declares an entity (FCD has no DTD)");
  }

  void Parse(bool last) {
    const XML_Status parsed =
        XML_Parse(parser_, piece_.data(), static_cast<int>(piece_.size()), last ? 1 : 0);
    parsed_bytes_ += static_cast<int64_t>(piece_.size());
    piece_.clear();
    if (!status_.ok()) return;  // a handler's error
    if (parsed != XML_STATUS_OK) {
      status_ = absl::InvalidArgumentError(absl::StrCat(
          name_, ":", XML_GetCurrentLineNumber(parser_),
          ": not a SUMO FCD file: XML error: ", XML_ErrorString(XML_GetErrorCode(parser_))));
      return;
    }
    // Between calls expat's position is the start of the token it has not finished (-1 before
    // its first event, when all of the input is unfinished).
    const int64_t unfinished =
        parsed_bytes_ - std::max<int64_t>(XML_GetCurrentByteIndex(parser_), 0);
    if (!last && unfinished > kMaxTokenBytes) {
      status_ = absl::InvalidArgumentError(
          absl::StrCat(name_, ":", Line(),
                       ": not a SUMO FCD file: an XML token (a tag, a comment or a declaration) "
                       "runs past ",
                       kMaxTokenBytes, " bytes, the limit"));
    }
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
    if (++depth_ > kMaxDepth) {
      FailAt(absl::StrCat("not a SUMO FCD file: elements nested more than ", kMaxDepth,
                          " deep, the limit (FCD nests 3)"));
      return;
    }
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
    if (absl::Status s = problems_.Add(kind, Line(), what); !s.ok()) {
      Fail(std::move(s));
      return;
    }
    if (!tainted_[v]) {
      tainted_[v] = 1;
      report_.rows_rejected += static_cast<int64_t>(tracks_[v].size());
      std::vector<TrackRow>().swap(tracks_[v]);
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
    std::vector<TrackRow>& track = tracks_[v];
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
    TrackRow row;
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
  TrackReadReport report_;
  ProblemLog problems_;       // after report_, which it writes to
  std::string piece_;         // the XML not yet given to expat, less than kPieceBytes
  int64_t parsed_bytes_ = 0;  // given to expat
  int depth_ = 0;
  bool root_seen_ = false;
  bool in_timestep_ = false;
  int64_t frame_ = -1;
  int64_t timesteps_ = 0;
  int64_t rows_ = 0;
  absl::flat_hash_map<std::string, int32_t> ids_;
  std::vector<std::string> sumo_ids_;
  std::vector<std::vector<TrackRow>> tracks_;  // by vehicle number − 1
  std::vector<char> tainted_;
};

}  // namespace

absl::StatusOr<SumoFcdFile> ReadSumoFcd(const std::string& path, const SumoFcdOptions& options) {
  if (!(options.lane_width_m > 0) || !std::isfinite(options.lane_width_m) ||
      !std::isfinite(options.median_y_m)) {
    return absl::InvalidArgumentError("the SUMO lane width must be > 0 and the median y finite");
  }
  FcdParse parse(path, options);
  // Gzip or plain is decided by the first bytes; FCD is bounded by max_rows, not by its size.
  std::optional<GzipInflater> gzip;
  bool first = true;
  auto feed_xml = [&](absl::string_view xml) { return parse.Feed(xml); };
  Sha256Hasher sha;
  absl::Status status = ReadFileInChunks(path, kChunkBytes, [&](absl::string_view bytes) {
    sha.Update(bytes);
    if (first) {
      first = false;
      if (IsGzip(bytes)) gzip.emplace(path, std::numeric_limits<int64_t>::max());
    }
    return gzip ? gzip->Feed(bytes, feed_xml) : feed_xml(bytes);
  });
  if (status.ok() && gzip) status = gzip->Finish();
  if (status.ok()) status = parse.Close();
  if (!status.ok()) return status;
  SumoFcdFile out = parse.Finish();
  out.file.sha256 = sha.HexDigest();
  return out;
}

}  // namespace trajpred
