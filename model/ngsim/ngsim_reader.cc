#include "model/ngsim/ngsim_reader.h"

#include <zlib.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstring>
#include <set>

#include "absl/status/status.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

namespace trajpred {
namespace {

// A frame is 100 ms; rows of one period share Global_Time − 100 ms × Frame_ID up to clock
// jitter, and periods start minutes apart.
constexpr int64_t kFrameMs = 100;
constexpr int64_t kPeriodToleranceMs = 60'000;
constexpr int kMaxFields = 32;
// Bounds that no real recording comes near, so that later arithmetic (frame ± 50, lane ± 1,
// per-frame tables, float coordinates) can neither overflow nor exhaust memory on hostile input.
constexpr int32_t kMaxFrame = 1'000'000;                // 27 hours at 10 Hz
constexpr int64_t kMaxGlobalTimeMs = int64_t{1} << 50;  // year 37648
constexpr double kMaxCoordinateFt = 1e7;
constexpr int32_t kMaxLane = 10'000;

// The 18 columns of the original files, in their order.
constexpr std::array<const char*, 18> kStandardColumns = {
    "vehicle_id", "frame_id", "total_frames", "global_time", "local_x",       "local_y",
    "global_x",   "global_y", "v_length",     "v_width",     "v_class",       "v_vel",
    "v_acc",      "lane_id",  "preceding",    "following",   "space_headway", "time_headway"};

std::string Canonical(absl::string_view header_name) {
  std::string name = absl::AsciiStrToLower(absl::StripAsciiWhitespace(header_name));
  if (name.size() >= 2 && name.front() == '"' && name.back() == '"') {
    name = name.substr(1, name.size() - 2);
  }
  if (name == "preceeding") return "preceding";
  if (name == "space_hdwy") return "space_headway";
  if (name == "time_hdwy") return "time_headway";
  if (name == "v_len") return "v_length";
  return name;
}

struct Layout {
  NgsimShape shape = NgsimShape::kWhitespaceText;
  char delimiter = 0;  // ',' or 0 for runs of spaces and tabs
  int fields = 0;
  int vehicle = -1, frame = -1, time = -1, x = -1, y = -1, lane = -1, preceding = -1,
      following = -1, location = -1;
  std::vector<int> other_numeric;  // the remaining standard columns, checked to be numbers
  std::vector<std::string> names;  // for messages
};

// Splits one line (without its newline) into at most kMaxFields + 1 fields; returns the count.
int SplitFields(absl::string_view line, char delimiter, absl::string_view* out) {
  const char* p = line.data();
  const char* end = p + line.size();
  int n = 0;
  if (delimiter != 0) {
    // Fields are a few bytes long: a plain loop beats a memchr call per field.
    const char* start = p;
    for (; p != end; ++p) {
      if (*p != delimiter) continue;
      if (n > kMaxFields) return n;
      out[n++] = absl::string_view(start, p - start);
      start = p + 1;
    }
    if (n > kMaxFields) return n;
    out[n++] = absl::string_view(start, end - start);
    return n;
  }
  while (true) {
    while (p < end && (*p == ' ' || *p == '\t')) ++p;
    if (p == end) return n;
    const char* start = p;
    while (p < end && *p != ' ' && *p != '\t') ++p;
    if (n > kMaxFields) return n;
    out[n++] = absl::string_view(start, p - start);
  }
}

absl::string_view Trim(absl::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

// Integers may be written with a zero fraction ("12.000"), as some exports do.
template <typename Int>
bool ParseInt(absl::string_view s, Int* value) {
  s = Trim(s);
  const char* end = s.data() + s.size();
  auto [ptr, ec] = std::from_chars(s.data(), end, *value);
  if (ec != std::errc() || ptr == s.data()) return false;
  if (ptr != end && *ptr == '.') {
    ++ptr;
    while (ptr != end && *ptr == '0') ++ptr;
  }
  return ptr == end;
}

bool ParseDouble(absl::string_view s, double* value) {
  s = Trim(s);
  const char* end = s.data() + s.size();
  auto [ptr, ec] = std::from_chars(s.data(), end, *value);
  return ec == std::errc() && ptr == end && ptr != s.data() && std::isfinite(*value);
}

// A cheap syntax check for the columns the pipeline does not use: [+-]digits[.digits][e[+-]digits].
bool LooksNumeric(absl::string_view s) {
  s = Trim(s);
  size_t i = 0;
  if (i < s.size() && (s[i] == '-' || s[i] == '+')) ++i;
  size_t digits = 0;
  while (i < s.size() && absl::ascii_isdigit(s[i])) ++i, ++digits;
  if (i < s.size() && s[i] == '.') {
    ++i;
    while (i < s.size() && absl::ascii_isdigit(s[i])) ++i, ++digits;
  }
  if (digits == 0) return false;
  if (i < s.size() && (s[i] == 'e' || s[i] == 'E')) {
    ++i;
    if (i < s.size() && (s[i] == '-' || s[i] == '+')) ++i;
    size_t exp_digits = 0;
    while (i < s.size() && absl::ascii_isdigit(s[i])) ++i, ++exp_digits;
    if (exp_digits == 0) return false;
  }
  return i == s.size();
}

absl::StatusOr<Layout> LayoutFromHeader(absl::string_view name, absl::string_view header) {
  Layout layout;
  layout.delimiter = absl::StrContains(header, ',') ? ',' : 0;
  absl::string_view fields[kMaxFields + 2];
  const int n = SplitFields(header, layout.delimiter, fields);
  if (n > kMaxFields)
    return absl::InvalidArgumentError(absl::StrCat(name, ":1: header has too many columns"));
  layout.fields = n;
  std::map<std::string, int> index;
  for (int i = 0; i < n; ++i) {
    std::string c = Canonical(fields[i]);
    if (!index.emplace(c, i).second) {
      return absl::InvalidArgumentError(absl::StrCat(name, ":1: column '", c, "' appears twice"));
    }
    layout.names.push_back(std::string(Trim(fields[i])));
  }
  auto need = [&](const char* column, int* out) -> absl::Status {
    auto it = index.find(column);
    if (it == index.end()) {
      return absl::InvalidArgumentError(
          absl::StrCat(name, ":1: header has no column '", column, "' (or its old spelling)"));
    }
    *out = it->second;
    return absl::OkStatus();
  };
  for (auto [column, out] :
       std::initializer_list<std::pair<const char*, int*>>{{"vehicle_id", &layout.vehicle},
                                                           {"frame_id", &layout.frame},
                                                           {"global_time", &layout.time},
                                                           {"local_x", &layout.x},
                                                           {"local_y", &layout.y},
                                                           {"lane_id", &layout.lane},
                                                           {"preceding", &layout.preceding},
                                                           {"following", &layout.following}}) {
    if (absl::Status s = need(column, out); !s.ok()) return s;
  }
  const std::set<int> used = {layout.vehicle, layout.frame, layout.time,      layout.x,
                              layout.y,       layout.lane,  layout.preceding, layout.following};
  for (const char* column : kStandardColumns) {
    auto it = index.find(column);
    if (it != index.end() && !used.count(it->second)) layout.other_numeric.push_back(it->second);
  }
  if (auto it = index.find("location"); it != index.end()) {
    layout.location = it->second;
    layout.shape = NgsimShape::kCombinedCsv;
  } else {
    layout.shape = NgsimShape::kPeriodCsv;
  }
  return layout;
}

Layout HeaderlessLayout(absl::string_view first_line) {
  Layout layout;
  layout.delimiter = absl::StrContains(first_line, ',') ? ',' : 0;
  layout.shape = NgsimShape::kWhitespaceText;
  layout.fields = static_cast<int>(kStandardColumns.size());
  layout.vehicle = 0;
  layout.frame = 1;
  layout.time = 3;
  layout.x = 4;
  layout.y = 5;
  layout.lane = 13;
  layout.preceding = 14;
  layout.following = 15;
  layout.other_numeric = {2, 6, 7, 8, 9, 10, 11, 12, 16, 17};
  for (const char* c : kStandardColumns) layout.names.push_back(c);
  return layout;
}

// Counts problems and keeps the first messages; in strict mode the first one is the result.
class Problems {
 public:
  Problems(absl::string_view name, bool strict, NgsimReadReport* report)
      : name_(name), strict_(strict), report_(report) {}

  absl::Status Add(const char* kind, uint32_t line, absl::string_view what) {
    std::string message = absl::StrCat(name_, ":", line, ": ", what);
    if (strict_) return absl::InvalidArgumentError(message);
    ++report_->problem_counts[kind];
    if (report_->problems.size() < kMaxReportedProblems) report_->problems.push_back(message);
    return absl::OkStatus();
  }

 private:
  absl::string_view name_;
  bool strict_;
  NgsimReadReport* report_;
};

absl::string_view Shown(absl::string_view field) {
  field = Trim(field);
  return field.size() > 40 ? field.substr(0, 40) : field;
}

}  // namespace

const char* NgsimShapeName(NgsimShape shape) {
  switch (shape) {
    case NgsimShape::kWhitespaceText:
      return "headerless-text";
    case NgsimShape::kPeriodCsv:
      return "period-csv";
    case NgsimShape::kCombinedCsv:
      return "combined-csv";
    case NgsimShape::kSumoFcd:
      return "sumo-fcd";
  }
  return "?";
}

const NgsimTrack* NgsimRecording::FindTrack(int32_t vehicle_id) const {
  auto it = std::lower_bound(tracks.begin(), tracks.end(), vehicle_id,
                             [](const NgsimTrack& t, int32_t id) { return t.vehicle_id < id; });
  return it != tracks.end() && it->vehicle_id == vehicle_id ? &*it : nullptr;
}

absl::StatusOr<std::string> Gunzip(absl::string_view name, absl::string_view gz,
                                   int64_t max_bytes) {
  constexpr size_t kSlack = 1 << 16;  // room inflate needs beyond the output so far
  const size_t limit = static_cast<size_t>(std::max<int64_t>(max_bytes, 0));
  z_stream zs{};
  if (inflateInit2(&zs, 15 + 16) != Z_OK) return absl::InternalError("zlib inflateInit2 failed");
  // The gzip trailer holds the size mod 2^32 of the (last) member: a good first guess.
  size_t guess = gz.size() * 4;
  if (gz.size() >= 18) {
    const auto* t = reinterpret_cast<const unsigned char*>(gz.data() + gz.size() - 4);
    const size_t isize = t[0] | t[1] << 8 | t[2] << 16 | static_cast<size_t>(t[3]) << 24;
    if (isize > guess && isize < gz.size() * size_t{1032}) guess = isize;
  }
  std::string out;
  out.resize(std::min(guess, limit) + kSlack);
  size_t in_pos = 0;
  size_t out_pos = 0;
  absl::Status status;
  while (true) {
    if (zs.avail_in == 0 && in_pos < gz.size()) {
      const size_t n = std::min<size_t>(gz.size() - in_pos, 1u << 30);
      zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(gz.data() + in_pos));
      zs.avail_in = static_cast<uInt>(n);
      in_pos += n;
    }
    if (out.size() - out_pos < kSlack) out.resize(std::min(out.size() * 2, limit + kSlack));
    const size_t room = std::min<size_t>(out.size() - out_pos, 1u << 30);
    zs.next_out = reinterpret_cast<Bytef*>(out.data() + out_pos);
    zs.avail_out = static_cast<uInt>(room);
    const int ret = inflate(&zs, Z_NO_FLUSH);
    out_pos += room - zs.avail_out;
    if (out_pos > limit) {
      status = absl::ResourceExhaustedError(
          absl::StrCat(name, ": gzip data inflates to more than the limit of ", limit, " bytes"));
      break;
    }
    if (ret == Z_STREAM_END) {
      if (zs.avail_in == 0 && in_pos == gz.size()) break;
      // Another gzip member follows (files joined with cat), or trailing garbage.
      if (inflateReset(&zs) != Z_OK) {
        status = absl::InternalError("zlib inflateReset failed");
        break;
      }
      continue;
    }
    if (ret == Z_BUF_ERROR && zs.avail_in == 0 && in_pos == gz.size()) {
      status = absl::InvalidArgumentError(absl::StrCat(name, ": gzip data is truncated"));
      break;
    }
    if (ret != Z_OK && ret != Z_BUF_ERROR) {
      status = absl::InvalidArgumentError(absl::StrCat(
          name, ": corrupt gzip data (", zs.msg != nullptr ? zs.msg : "zlib error", ")"));
      break;
    }
  }
  inflateEnd(&zs);
  if (!status.ok()) return status;
  out.resize(out_pos);
  return out;
}

absl::StatusOr<NgsimFile> ParseNgsim(absl::string_view name, absl::string_view bytes,
                                     const NgsimReadOptions& options) {
  NgsimFile file;
  file.name = std::string(name);
  NgsimReadReport& report = file.report;
  Problems problems(name, options.strict, &report);

  std::string inflated;
  absl::string_view text = bytes;
  if (bytes.size() >= 2 && static_cast<unsigned char>(bytes[0]) == 0x1f &&
      static_cast<unsigned char>(bytes[1]) == 0x8b) {
    absl::StatusOr<std::string> out = Gunzip(name, bytes, options.max_inflated_bytes);
    if (!out.ok()) return out.status();
    inflated = std::move(*out);
    text = inflated;
  }

  // Lines, with "\r\n" tolerated; the first non-empty one decides the shape.
  size_t pos = 0;
  uint32_t line_no = 0;
  auto next_line = [&](absl::string_view* line) {
    if (pos >= text.size()) return false;
    const char* start = text.data() + pos;
    const char* nl = static_cast<const char*>(std::memchr(start, '\n', text.size() - pos));
    const size_t len = nl == nullptr ? text.size() - pos : nl - start;
    *line = absl::string_view(start, len);
    if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
    pos += len + 1;
    ++line_no;
    return true;
  };
  auto blank = [](absl::string_view line) {
    for (char c : line) {
      if (c != ' ' && c != '\t') return false;
    }
    return true;
  };

  absl::string_view line;
  bool have_line = false;
  while ((have_line = next_line(&line)) && blank(line)) {
  }
  if (!have_line) return absl::InvalidArgumentError(absl::StrCat(name, ": no data"));
  if (std::memchr(line.data(), '\0', line.size()) != nullptr) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ":", line_no, ": binary data, not an NGSIM text file"));
  }
  Layout layout;
  const bool has_header = absl::StrContains(absl::AsciiStrToLower(line), "vehicle_id");
  if (has_header) {
    absl::StatusOr<Layout> l = LayoutFromHeader(name, line);
    if (!l.ok()) return l.status();
    layout = std::move(*l);
    have_line = false;
  } else {
    layout = HeaderlessLayout(line);
  }
  report.shape = layout.shape;
  const std::string location = absl::AsciiStrToLower(options.location);

  std::vector<NgsimRow> rows;
  rows.reserve(text.size() / 100);
  std::set<int32_t> tainted;  // vehicles with a broken row: their tracks are dropped
  int64_t broken_rows = 0;    // broken rows that name no vehicle, or that were dropped outright
  absl::string_view fields[kMaxFields + 2];

  while (have_line || next_line(&line)) {
    have_line = false;
    if (blank(line)) continue;
    ++report.data_lines;
    const int n = SplitFields(line, layout.delimiter, fields);
    if (n != layout.fields) {
      int32_t v;
      const bool named = n > layout.vehicle && ParseInt(fields[layout.vehicle], &v) && v > 0;
      if (named) tainted.insert(v);
      ++broken_rows;
      if (absl::Status s = problems.Add(
              "malformed_line", line_no,
              absl::StrCat("line has ",
                           n > kMaxFields ? absl::StrCat("over ", kMaxFields) : absl::StrCat(n),
                           " fields, expected ", layout.fields));
          !s.ok()) {
        return s;
      }
      continue;
    }
    if (layout.location >= 0) {
      absl::string_view loc = Trim(fields[layout.location]);
      if (loc.size() >= 2 && loc.front() == '"' && loc.back() == '"')
        loc = loc.substr(1, loc.size() - 2);
      if (!absl::EqualsIgnoreCase(loc, location)) {
        ++report.rows_other_location;
        continue;
      }
    }
    NgsimRow row;
    row.line = line_no;
    int bad = -1;
    const char* why = "";
    // Records the first failing column; returns whether all is well so far. The range test is
    // a callable so that it runs after the parse has stored the value.
    auto check = [&](int column, bool parsed, auto in_range) {
      if (bad >= 0) return false;
      if (!parsed || !in_range()) {
        bad = column;
        why = parsed ? "is out of range" : "is not a number";
      }
      return bad < 0;
    };
    check(layout.vehicle, ParseInt(fields[layout.vehicle], &row.vehicle_id),
          [&] { return row.vehicle_id > 0; });
    check(layout.frame, ParseInt(fields[layout.frame], &row.frame),
          [&] { return row.frame >= 0 && row.frame <= kMaxFrame; });
    check(layout.time, ParseInt(fields[layout.time], &row.global_time_ms),
          [&] { return row.global_time_ms >= 0 && row.global_time_ms <= kMaxGlobalTimeMs; });
    check(layout.x, ParseDouble(fields[layout.x], &row.x),
          [&] { return std::abs(row.x) <= kMaxCoordinateFt; });
    check(layout.y, ParseDouble(fields[layout.y], &row.y),
          [&] { return std::abs(row.y) <= kMaxCoordinateFt; });
    check(layout.lane, ParseInt(fields[layout.lane], &row.lane),
          [&] { return std::abs(row.lane) <= kMaxLane; });
    check(layout.preceding, ParseInt(fields[layout.preceding], &row.preceding),
          [&] { return row.preceding >= 0; });
    check(layout.following, ParseInt(fields[layout.following], &row.following),
          [&] { return row.following >= 0; });
    for (int c : layout.other_numeric) {
      if (!check(c, LooksNumeric(fields[c]), [] { return true; })) break;
    }
    if (bad >= 0) {
      ++broken_rows;
      if (bad != layout.vehicle) tainted.insert(row.vehicle_id);
      if (absl::Status s = problems.Add(
              "bad_field", line_no,
              absl::StrCat(layout.names[bad], " ", why, ": '", Shown(fields[bad]), "'"));
          !s.ok()) {
        return s;
      }
      continue;
    }
    rows.push_back(row);
  }

  // Recording periods: clusters of Global_Time − 100 ms × Frame_ID. A row joins the latest
  // period whose start is within the tolerance, else starts one; so starts lie more than the
  // tolerance apart and at most two are near any row. They are found in an ordered index: a
  // scan of every start made a file whose every row starts a period quadratic.
  std::vector<int64_t> starts;
  std::map<int64_t, uint32_t> start_index;  // start → its index in `starts`
  std::vector<uint32_t> period_of(rows.size());
  size_t last = 0;
  for (size_t i = 0; i < rows.size(); ++i) {
    const int64_t t0 = rows[i].global_time_ms - kFrameMs * rows[i].frame;
    if (starts.empty() || std::llabs(t0 - starts[last]) > kPeriodToleranceMs) {
      last = starts.size();
      for (auto it = start_index.lower_bound(t0 - kPeriodToleranceMs);
           it != start_index.end() && it->first <= t0 + kPeriodToleranceMs; ++it) {
        if (last == starts.size() || it->second > last) last = it->second;
      }
      if (last == starts.size()) {
        start_index.emplace(t0, static_cast<uint32_t>(starts.size()));
        starts.push_back(t0);
      }
    }
    period_of[i] = static_cast<uint32_t>(last);
  }
  std::vector<uint32_t> order(starts.size());
  for (size_t k = 0; k < order.size(); ++k) order[k] = static_cast<uint32_t>(k);
  std::sort(order.begin(), order.end(),
            [&](uint32_t a, uint32_t b) { return starts[a] < starts[b]; });
  std::vector<uint32_t> rank(starts.size());
  for (size_t k = 0; k < order.size(); ++k) rank[order[k]] = static_cast<uint32_t>(k);

  std::vector<std::vector<NgsimRow>> by_period(starts.size());
  if (starts.size() == 1) {
    by_period[0] = std::move(rows);
  } else {
    for (size_t i = 0; i < rows.size(); ++i) by_period[rank[period_of[i]]].push_back(rows[i]);
    rows.clear();
  }

  std::set<int32_t> dropped;
  for (size_t p = 0; p < by_period.size(); ++p) {
    std::vector<NgsimRow>& pr = by_period[p];
    auto key_less = [](const NgsimRow& a, const NgsimRow& b) {
      return a.vehicle_id != b.vehicle_id ? a.vehicle_id < b.vehicle_id : a.frame < b.frame;
    };
    if (!std::is_sorted(pr.begin(), pr.end(), key_less)) {
      std::stable_sort(pr.begin(), pr.end(), key_less);  // stable: repeats stay in line order
    }
    NgsimRecording rec;
    rec.start_time_ms = starts[order[p]];
    size_t kept = 0;  // rows of accepted tracks are compacted to the front of pr, in place
    for (size_t b = 0; b < pr.size();) {
      size_t e = b + 1;
      while (e < pr.size() && pr[e].vehicle_id == pr[b].vehicle_id) ++e;
      const int32_t v = pr[b].vehicle_id;
      bool ok = !tainted.count(v);
      for (size_t i = b + 1; i < e && ok; ++i) {
        const NgsimRow& a = pr[i - 1];
        const NgsimRow& c = pr[i];
        absl::Status s;
        if (c.frame == a.frame) {
          s = problems.Add("repeated_row", c.line,
                           absl::StrCat("repeated (Vehicle_ID ", v, ", Frame_ID ", c.frame,
                                        "), first at line ", a.line));
          ok = false;
        } else if (c.frame != a.frame + 1) {
          s = problems.Add("track_gap", c.line,
                           absl::StrCat("gap in the track of vehicle ", v, ": frame ", a.frame,
                                        " (line ", a.line, ") is followed by frame ", c.frame));
          ok = false;
        } else if (c.global_time_ms - a.global_time_ms != kFrameMs) {
          s = problems.Add("time_step", c.line,
                           absl::StrCat("vehicle ", v, ": Global_Time steps by ",
                                        c.global_time_ms - a.global_time_ms, " ms from frame ",
                                        a.frame, " (line ", a.line, "), expected 100"));
          ok = false;
        }
        if (!s.ok()) return s;
      }
      if (ok) {
        rec.tracks.push_back({v, pr[b].frame, kept, e - b});
        if (kept != b) std::move(pr.begin() + b, pr.begin() + e, pr.begin() + kept);
        kept += e - b;
      } else {
        dropped.insert(v);
        report.rows_rejected += static_cast<int64_t>(e - b);
      }
      b = e;
    }
    pr.resize(kept);
    rec.rows = std::move(pr);
    report.rows_accepted += static_cast<int64_t>(rec.rows.size());
    if (!rec.tracks.empty()) file.recordings.push_back(std::move(rec));
  }
  // Vehicles whose only rows were broken are dropped too.
  for (int32_t v : tainted) dropped.insert(v);
  report.rows_rejected += broken_rows;
  report.tracks_dropped = static_cast<int64_t>(dropped.size());
  report.dropped_vehicles.assign(dropped.begin(), dropped.end());
  return file;
}

}  // namespace trajpred
