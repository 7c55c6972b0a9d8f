#include "model/tracks/ngsim_reader.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstring>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/types/span.h"
#include "model/tracks/problem_log.h"
#include "util/gzip.h"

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
  TrackFileShape shape = TrackFileShape::kNgsimText;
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
    layout.shape = TrackFileShape::kNgsimCombinedCsv;
  } else {
    layout.shape = TrackFileShape::kNgsimPeriodCsv;
  }
  return layout;
}

Layout HeaderlessLayout(absl::string_view first_line) {
  Layout layout;
  layout.delimiter = absl::StrContains(first_line, ',') ? ',' : 0;
  layout.shape = TrackFileShape::kNgsimText;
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

absl::string_view Shown(absl::string_view field) {
  field = Trim(field);
  return field.size() > 40 ? field.substr(0, 40) : field;
}

bool Blank(absl::string_view line) {
  for (char c : line) {
    if (c != ' ' && c != '\t') return false;
  }
  return true;
}

// The lines of a text without their ends ("\r\n" tolerated), numbered from 1.
class Lines {
 public:
  explicit Lines(absl::string_view text) : text_(text) {}

  bool Next(absl::string_view* line) {
    if (pos_ >= text_.size()) return false;
    const char* start = text_.data() + pos_;
    const char* nl = static_cast<const char*>(std::memchr(start, '\n', text_.size() - pos_));
    const size_t len = nl == nullptr ? text_.size() - pos_ : nl - start;
    *line = absl::string_view(start, len);
    if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
    pos_ += len + 1;
    ++number_;
    return true;
  }
  uint32_t number() const { return number_; }  // of the line Next gave last

 private:
  absl::string_view text_;
  size_t pos_ = 0;
  uint32_t number_ = 0;
};

// The columns the pipeline uses from one line's fields, each parsed and range-checked. Returns
// the first failing column (and why), or -1 when the row is good.
int ParseRow(const Layout& layout, const absl::string_view* fields, TrackRow* row,
             const char** why) {
  int bad = -1;
  // Records the first failing column; returns whether all is well so far. The range test is a
  // callable so that it runs after the parse has stored the value.
  auto check = [&](int column, bool parsed, auto in_range) {
    if (bad >= 0) return false;
    if (!parsed || !in_range()) {
      bad = column;
      *why = parsed ? "is out of range" : "is not a number";
    }
    return bad < 0;
  };
  check(layout.vehicle, ParseInt(fields[layout.vehicle], &row->vehicle_id),
        [&] { return row->vehicle_id > 0; });
  check(layout.frame, ParseInt(fields[layout.frame], &row->frame),
        [&] { return row->frame >= 0 && row->frame <= kMaxFrame; });
  check(layout.time, ParseInt(fields[layout.time], &row->global_time_ms),
        [&] { return row->global_time_ms >= 0 && row->global_time_ms <= kMaxGlobalTimeMs; });
  check(layout.x, ParseDouble(fields[layout.x], &row->x),
        [&] { return std::abs(row->x) <= kMaxCoordinateFt; });
  check(layout.y, ParseDouble(fields[layout.y], &row->y),
        [&] { return std::abs(row->y) <= kMaxCoordinateFt; });
  check(layout.lane, ParseInt(fields[layout.lane], &row->lane),
        [&] { return std::abs(row->lane) <= kMaxLane; });
  check(layout.preceding, ParseInt(fields[layout.preceding], &row->preceding),
        [&] { return row->preceding >= 0; });
  check(layout.following, ParseInt(fields[layout.following], &row->following),
        [&] { return row->following >= 0; });
  for (int c : layout.other_numeric) {
    if (!check(c, LooksNumeric(fields[c]), [] { return true; })) break;
  }
  return bad;
}

// Data lines into rows. A broken line is a problem, and the vehicle it names (if it names one)
// is tainted: its tracks are dropped in every period.
class RowReader {
 public:
  RowReader(const Layout& layout, const std::string& location, ProblemLog* problems,
            TrackReadReport* report)
      : layout_(layout), location_(location), problems_(problems), report_(report) {}

  absl::Status Read(absl::string_view line, uint32_t line_no) {
    if (Blank(line)) return absl::OkStatus();
    ++report_->data_lines;
    const int n = SplitFields(line, layout_.delimiter, fields_);
    if (n != layout_.fields) {
      int32_t v;
      if (n > layout_.vehicle && ParseInt(fields_[layout_.vehicle], &v) && v > 0) {
        tainted_.insert(v);
      }
      ++broken_rows_;
      return problems_->Add(
          "malformed_line", line_no,
          absl::StrCat("line has ",
                       n > kMaxFields ? absl::StrCat("over ", kMaxFields) : absl::StrCat(n),
                       " fields, expected ", layout_.fields));
    }
    if (layout_.location >= 0) {
      absl::string_view loc = Trim(fields_[layout_.location]);
      if (loc.size() >= 2 && loc.front() == '"' && loc.back() == '"') {
        loc = loc.substr(1, loc.size() - 2);
      }
      if (!absl::EqualsIgnoreCase(loc, location_)) {
        ++report_->rows_other_location;
        return absl::OkStatus();
      }
    }
    TrackRow row;
    row.line = line_no;
    const char* why = "";
    if (const int bad = ParseRow(layout_, fields_, &row, &why); bad >= 0) {
      ++broken_rows_;
      if (bad != layout_.vehicle) tainted_.insert(row.vehicle_id);
      return problems_->Add(
          "bad_field", line_no,
          absl::StrCat(layout_.names[bad], " ", why, ": '", Shown(fields_[bad]), "'"));
    }
    rows_.push_back(row);
    return absl::OkStatus();
  }

  std::vector<TrackRow>& rows() { return rows_; }
  const std::set<int32_t>& tainted() const { return tainted_; }
  int64_t broken_rows() const { return broken_rows_; }  // also those naming no vehicle

 private:
  const Layout& layout_;
  const std::string& location_;
  ProblemLog* problems_;
  TrackReadReport* report_;
  absl::string_view fields_[kMaxFields + 2];
  std::vector<TrackRow> rows_;
  std::set<int32_t> tainted_;
  int64_t broken_rows_ = 0;
};

struct Period {
  int64_t start_time_ms = 0;
  std::vector<TrackRow> rows;
};

// Recording periods: clusters of Global_Time − 100 ms × Frame_ID, by start time. A row joins the
// latest period whose start is within the tolerance, else starts one; so starts lie more than
// the tolerance apart and at most two are near any row. They are found in an ordered index: a
// scan of every start made a file whose every row starts a period quadratic.
std::vector<Period> SplitIntoPeriods(std::vector<TrackRow> rows) {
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

  std::vector<Period> periods(starts.size());
  for (size_t p = 0; p < periods.size(); ++p) periods[p].start_time_ms = starts[order[p]];
  if (starts.size() == 1) {
    periods[0].rows = std::move(rows);
  } else {
    for (size_t i = 0; i < rows.size(); ++i) periods[rank[period_of[i]]].rows.push_back(rows[i]);
  }
  return periods;
}

// One vehicle's rows in a period, sorted by frame: its first repeated frame, gap or time step
// other than 100 ms is reported, and makes the result false.
absl::StatusOr<bool> TrackIsWhole(absl::Span<const TrackRow> rows, ProblemLog* problems) {
  for (size_t i = 1; i < rows.size(); ++i) {
    const TrackRow& a = rows[i - 1];
    const TrackRow& c = rows[i];
    const int32_t v = c.vehicle_id;
    absl::Status s;
    if (c.frame == a.frame) {
      s = problems->Add("repeated_row", c.line,
                        absl::StrCat("repeated (Vehicle_ID ", v, ", Frame_ID ", c.frame,
                                     "), first at line ", a.line));
    } else if (c.frame != a.frame + 1) {
      s = problems->Add("track_gap", c.line,
                        absl::StrCat("gap in the track of vehicle ", v, ": frame ", a.frame,
                                     " (line ", a.line, ") is followed by frame ", c.frame));
    } else if (c.global_time_ms - a.global_time_ms != kFrameMs) {
      s = problems->Add("time_step", c.line,
                        absl::StrCat("vehicle ", v, ": Global_Time steps by ",
                                     c.global_time_ms - a.global_time_ms, " ms from frame ",
                                     a.frame, " (line ", a.line, "), expected 100"));
    } else {
      continue;
    }
    if (!s.ok()) return s;
    return false;
  }
  return true;
}

// The period's whole tracks as a recording; the vehicles of the others (and the tainted ones)
// go to `dropped`, their rows counted as rejected.
absl::StatusOr<Recording> RecordingOf(Period period, const std::set<int32_t>& tainted,
                                      ProblemLog* problems, TrackReadReport* report,
                                      std::set<int32_t>* dropped) {
  std::vector<TrackRow>& rows = period.rows;
  auto key_less = [](const TrackRow& a, const TrackRow& b) {
    return a.vehicle_id != b.vehicle_id ? a.vehicle_id < b.vehicle_id : a.frame < b.frame;
  };
  if (!std::is_sorted(rows.begin(), rows.end(), key_less)) {
    std::stable_sort(rows.begin(), rows.end(), key_less);  // stable: repeats stay in line order
  }
  Recording rec;
  rec.start_time_ms = period.start_time_ms;
  size_t kept = 0;  // rows of accepted tracks are compacted to the front of `rows`, in place
  for (size_t b = 0; b < rows.size();) {
    size_t e = b + 1;
    while (e < rows.size() && rows[e].vehicle_id == rows[b].vehicle_id) ++e;
    const int32_t v = rows[b].vehicle_id;
    bool whole = false;
    if (!tainted.count(v)) {
      absl::StatusOr<bool> checked =
          TrackIsWhole(absl::MakeConstSpan(rows.data() + b, e - b), problems);
      if (!checked.ok()) return checked.status();
      whole = *checked;
    }
    if (whole) {
      rec.tracks.push_back({v, rows[b].frame, kept, e - b});
      if (kept != b) std::move(rows.begin() + b, rows.begin() + e, rows.begin() + kept);
      kept += e - b;
    } else {
      dropped->insert(v);
      report->rows_rejected += static_cast<int64_t>(e - b);
    }
    b = e;
  }
  rows.resize(kept);
  rec.rows = std::move(rows);
  report->rows_accepted += static_cast<int64_t>(rec.rows.size());
  return rec;
}

}  // namespace

absl::StatusOr<TrackFile> ParseNgsim(absl::string_view name, absl::string_view bytes,
                                     const NgsimReadOptions& options) {
  TrackFile file;
  file.name = std::string(name);
  TrackReadReport& report = file.report;
  ProblemLog problems(name, options.strict, &report);

  std::string inflated;
  absl::string_view text = bytes;
  if (IsGzip(bytes)) {
    absl::StatusOr<std::string> out = Gunzip(name, bytes, options.max_inflated_bytes);
    if (!out.ok()) return out.status();
    inflated = std::move(*out);
    text = inflated;
  }

  // The first non-blank line decides the shape: a header, or the first row of a headerless file.
  Lines lines(text);
  absl::string_view first;
  bool have_line = false;
  while ((have_line = lines.Next(&first)) && Blank(first)) {
  }
  if (!have_line) return absl::InvalidArgumentError(absl::StrCat(name, ": no data"));
  if (std::memchr(first.data(), '\0', first.size()) != nullptr) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ":", lines.number(), ": binary data, not an NGSIM text file"));
  }
  const bool has_header = absl::StrContains(absl::AsciiStrToLower(first), "vehicle_id");
  Layout layout;
  if (has_header) {
    absl::StatusOr<Layout> from_header = LayoutFromHeader(name, first);
    if (!from_header.ok()) return from_header.status();
    layout = *std::move(from_header);
  } else {
    layout = HeaderlessLayout(first);
  }
  report.shape = layout.shape;

  const std::string location = absl::AsciiStrToLower(options.location);
  RowReader reader(layout, location, &problems, &report);
  reader.rows().reserve(text.size() / 100);
  if (!has_header) {
    if (absl::Status s = reader.Read(first, lines.number()); !s.ok()) return s;
  }
  for (absl::string_view line; lines.Next(&line);) {
    if (absl::Status s = reader.Read(line, lines.number()); !s.ok()) return s;
  }

  std::set<int32_t> dropped;
  for (Period& period : SplitIntoPeriods(std::move(reader.rows()))) {
    absl::StatusOr<Recording> rec =
        RecordingOf(std::move(period), reader.tainted(), &problems, &report, &dropped);
    if (!rec.ok()) return rec.status();
    if (!rec->tracks.empty()) file.recordings.push_back(*std::move(rec));
  }
  // Vehicles whose only rows were broken are dropped too.
  for (int32_t v : reader.tainted()) dropped.insert(v);
  report.rows_rejected += reader.broken_rows();
  report.tracks_dropped = static_cast<int64_t>(dropped.size());
  report.dropped_vehicles.assign(dropped.begin(), dropped.end());
  return file;
}

}  // namespace trajpred
