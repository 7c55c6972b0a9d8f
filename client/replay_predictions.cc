#include "client/replay_predictions.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>
#include <system_error>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/string_view.h"
#include "util/file_io.h"

namespace trajpred::client {
namespace {

namespace v1 = trajpred::v1;

constexpr int kPoints = 10;
constexpr int kSlots = 9;

// The CSV columns, in order.
std::vector<std::string> CsvColumns() {
  std::vector<std::string> columns = {"frame", "time_us", "vehicle",
                                      "model", "version", "fallback"};
  for (int k = 1; k <= kPoints; ++k) {
    columns.push_back(absl::StrCat("x", k));
    columns.push_back(absl::StrCat("y", k));
  }
  for (int s = 0; s < kSlots; ++s) columns.push_back(absl::StrCat("neighbour", s));
  columns.push_back("slot_mask");
  return columns;
}

// The shortest text that parses back to exactly `v`.
std::string Shortest(double v) {
  char buffer[64];
  const std::to_chars_result r = std::to_chars(buffer, buffer + sizeof(buffer), v);
  return std::string(buffer, r.ptr);
}

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\r\n") == std::string::npos) return s;
  std::string quoted = "\"";
  for (char c : s) {
    if (c == '"') quoted += '"';
    quoted += c;
  }
  return quoted + "\"";
}

absl::StatusOr<PredictionRow> RowOf(const v1::FrameResult& result, const v1::VehiclePrediction& p) {
  if (p.future().points_size() != kPoints || p.neighbour_ids_size() != kSlots) {
    return absl::DataLossError(absl::StrCat(
        "frame ", result.frame_id(), ": vehicle ", p.vehicle_id(), ": the server sent ",
        p.future().points_size(), " future points and ", p.neighbour_ids_size(),
        " neighbour ids, expected ", kPoints, " and ", kSlots));
  }
  PredictionRow row;
  row.frame = result.frame_id();
  row.time_us = result.time_us();
  row.vehicle = p.vehicle_id();
  row.model = p.model().name();
  row.version = p.model().version();
  row.fallback = p.fallback();
  for (int k = 0; k < kPoints; ++k) {
    row.future[2 * k] = p.future().points(k).x();
    row.future[2 * k + 1] = p.future().points(k).y();
  }
  for (int s = 0; s < kSlots; ++s) row.neighbours[s] = p.neighbour_ids(s);
  row.slot_mask = p.slot_mask();
  return row;
}

std::string CsvLine(const PredictionRow& row) {
  std::string line =
      absl::StrCat(row.frame, ",", row.time_us, ",", row.vehicle, ",", CsvField(row.model), ",",
                   CsvField(row.version), ",", row.fallback ? "true" : "false");
  for (double v : row.future) absl::StrAppend(&line, ",", Shortest(v));
  for (int64_t id : row.neighbours) absl::StrAppend(&line, ",", id);
  absl::StrAppend(&line, ",", row.slot_mask);
  return line + "\n";
}

std::string JsonLine(const PredictionRow& row) {
  nlohmann::ordered_json future = nlohmann::ordered_json::array();
  for (int k = 0; k < kPoints; ++k) future.push_back({row.future[2 * k], row.future[2 * k + 1]});
  nlohmann::ordered_json j = {
      {"frame", row.frame}, {"time_us", row.time_us},       {"vehicle", row.vehicle},
      {"model", row.model}, {"version", row.version},       {"fallback", row.fallback},
      {"future", future},   {"neighbours", row.neighbours}, {"slot_mask", row.slot_mask}};
  return j.dump() + "\n";
}

// Reads a CSV text one record at a time (RFC 4180: quoted fields may hold commas, quotes and
// line breaks), so that a large file is never held as strings all at once.
class CsvReader {
 public:
  CsvReader(absl::string_view text, const std::string& path) : text_(text), path_(path) {}

  // The next non-blank record into *fields and the line it starts on into *line; false at the
  // end of the text.
  absl::StatusOr<bool> Next(std::vector<std::string>* fields, int64_t* line) {
    for (;;) {
      if (i_ >= text_.size()) return false;
      *line = line_;
      fields->assign(1, std::string());
      for (bool end = false; !end; ++i_) {
        if (i_ < text_.size() && text_[i_] == '"') {
          if (absl::Status s = Quoted(&fields->back(), *line); !s.ok()) return s;
        }
        while (i_ < text_.size() && text_[i_] != ',' && text_[i_] != '\n') {
          fields->back() += text_[i_++];
        }
        if (i_ >= text_.size() || text_[i_] == '\n') {
          end = true;
          ++line_;
        } else {
          fields->emplace_back();
        }
      }
      std::string& last = fields->back();
      if (!last.empty() && last.back() == '\r') last.pop_back();
      if (fields->size() > 1 || !fields->front().empty()) return true;
    }
  }

 private:
  // The quoted field starting at i_, appended to *field; i_ ends after the closing quote.
  absl::Status Quoted(std::string* field, int64_t line) {
    for (++i_; i_ < text_.size(); ++i_) {
      if (text_[i_] != '"') {
        if (text_[i_] == '\n') ++line_;
        *field += text_[i_];
      } else if (i_ + 1 < text_.size() && text_[i_ + 1] == '"') {
        *field += '"';
        ++i_;
      } else {
        ++i_;
        return absl::OkStatus();
      }
    }
    return absl::InvalidArgumentError(
        absl::StrCat(path_, " line ", line, ": a quoted field is not closed"));
  }

  absl::string_view text_;
  const std::string& path_;
  size_t i_ = 0;
  int64_t line_ = 1;
};

absl::Status ColumnError(const std::string& path, int64_t line, const std::string& column,
                         absl::string_view value, absl::string_view expected) {
  return absl::InvalidArgumentError(
      absl::StrCat(path, " line ", line, ": column ", column, " '", value, "' is not ", expected));
}

absl::StatusOr<std::vector<PredictionRow>> ReadCsv(absl::string_view text,
                                                   const std::string& path) {
  CsvReader reader(text, path);
  const std::vector<std::string> columns = CsvColumns();
  std::vector<std::string> fields;
  int64_t line = 0;
  absl::StatusOr<bool> more = reader.Next(&fields, &line);
  if (!more.ok()) return more.status();
  if (!*more || fields != columns) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, " line 1: the header is not ", absl::StrJoin(columns, ",")));
  }
  std::vector<PredictionRow> rows;
  while (true) {
    more = reader.Next(&fields, &line);
    if (!more.ok()) return more.status();
    if (!*more) break;
    if (fields.size() != columns.size()) {
      return absl::InvalidArgumentError(absl::StrCat(path, " line ", line, ": ", fields.size(),
                                                     " fields, expected ", columns.size()));
    }
    PredictionRow row;
    size_t c = 0;
    auto integer = [&](int64_t* out) {
      const bool ok = absl::SimpleAtoi(fields[c], out);
      ++c;
      return ok ? absl::OkStatus()
                : ColumnError(path, line, columns[c - 1], fields[c - 1], "an integer");
    };
    for (int64_t* out : {&row.frame, &row.time_us, &row.vehicle}) {
      if (absl::Status s = integer(out); !s.ok()) return s;
    }
    row.model = fields[c++];
    row.version = fields[c++];
    if (fields[c] != "true" && fields[c] != "false") {
      return ColumnError(path, line, columns[c], fields[c], "true or false");
    }
    row.fallback = fields[c++] == "true";
    for (double& v : row.future) {
      // from_chars reads exactly what Shortest wrote; finite values only.
      const std::string& f = fields[c];
      const std::from_chars_result res = std::from_chars(f.data(), f.data() + f.size(), v);
      if (f.empty() || res.ec != std::errc() || res.ptr != f.data() + f.size() ||
          !std::isfinite(v)) {
        return ColumnError(path, line, columns[c], f, "a finite number");
      }
      ++c;
    }
    for (int64_t& id : row.neighbours) {
      if (absl::Status s = integer(&id); !s.ok()) return s;
    }
    if (!absl::SimpleAtoi(fields[c], &row.slot_mask)) {
      return ColumnError(path, line, columns[c], fields[c], "an unsigned integer");
    }
    rows.push_back(std::move(row));
  }
  return rows;
}

absl::StatusOr<std::vector<PredictionRow>> ReadJsonLines(absl::string_view text,
                                                         const std::string& path) {
  std::vector<PredictionRow> rows;
  int64_t number = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++number;
    if (absl::StripAsciiWhitespace(line).empty()) continue;
    const nlohmann::json j = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
    auto error = [&](absl::string_view what) {
      return absl::InvalidArgumentError(absl::StrCat(path, " line ", number, ": ", what));
    };
    if (j.is_discarded() || !j.is_object()) return error("not a JSON object");
    PredictionRow row;
    for (auto [key, out] : {std::pair<const char*, int64_t*>{"frame", &row.frame},
                            {"time_us", &row.time_us},
                            {"vehicle", &row.vehicle}}) {
      if (!j.contains(key) || !j.at(key).is_number_integer()) {
        return error(absl::StrCat("\"", key, "\" is missing or not an integer"));
      }
      *out = j.at(key).get<int64_t>();
    }
    for (auto [key, out] :
         {std::pair<const char*, std::string*>{"model", &row.model}, {"version", &row.version}}) {
      if (!j.contains(key) || !j.at(key).is_string()) {
        return error(absl::StrCat("\"", key, "\" is missing or not a string"));
      }
      *out = j.at(key).get<std::string>();
    }
    if (!j.contains("fallback") || !j.at("fallback").is_boolean()) {
      return error("\"fallback\" is missing or not true/false");
    }
    row.fallback = j.at("fallback").get<bool>();
    const nlohmann::json* future = j.contains("future") ? &j.at("future") : nullptr;
    if (future == nullptr || !future->is_array() || future->size() != kPoints) {
      return error("\"future\" is missing or not 10 [x, y] points");
    }
    for (int k = 0; k < kPoints; ++k) {
      const nlohmann::json& p = (*future)[k];
      if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number()) {
        return error(absl::StrCat("\"future\" point ", k + 1, " is not [x, y]"));
      }
      row.future[2 * k] = p[0].get<double>();
      row.future[2 * k + 1] = p[1].get<double>();
    }
    const nlohmann::json* neighbours = j.contains("neighbours") ? &j.at("neighbours") : nullptr;
    if (neighbours == nullptr || !neighbours->is_array() || neighbours->size() != kSlots) {
      return error("\"neighbours\" is missing or not 9 ids");
    }
    for (int s = 0; s < kSlots; ++s) {
      if (!(*neighbours)[s].is_number_integer()) {
        return error(absl::StrCat("\"neighbours\" entry ", s, " is not an integer"));
      }
      row.neighbours[s] = (*neighbours)[s].get<int64_t>();
    }
    if (!j.contains("slot_mask") || !j.at("slot_mask").is_number_unsigned()) {
      return error("\"slot_mask\" is missing or not an unsigned integer");
    }
    row.slot_mask = j.at("slot_mask").get<uint32_t>();
    rows.push_back(std::move(row));
  }
  return rows;
}

}  // namespace

absl::StatusOr<PredictionsFormat> ChoosePredictionsFormat(const std::string& path,
                                                          const std::string& format) {
  if (format == "csv") return PredictionsFormat::kCsv;
  if (format == "jsonl") return PredictionsFormat::kJsonLines;
  if (!format.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("--out_format '", format, "' is not csv or jsonl"));
  }
  if (absl::EndsWithIgnoreCase(path, ".csv")) return PredictionsFormat::kCsv;
  if (absl::EndsWithIgnoreCase(path, ".jsonl")) return PredictionsFormat::kJsonLines;
  return absl::InvalidArgumentError(
      absl::StrCat("--out '", path,
                   "': the format follows the extension (.csv or .jsonl); for another name, give "
                   "--out_format=csv|jsonl"));
}

absl::StatusOr<std::unique_ptr<PredictionsWriter>> PredictionsWriter::Open(
    const std::string& path, PredictionsFormat format) {
  std::FILE* file = std::fopen(path.c_str(), "w");
  if (file == nullptr) {
    return absl::NotFoundError(
        absl::StrCat("--out: cannot open '", path, "' for writing: ", std::strerror(errno)));
  }
  std::unique_ptr<PredictionsWriter> writer(new PredictionsWriter(path, file, format));
  if (format == PredictionsFormat::kCsv) {
    const std::string header = absl::StrJoin(CsvColumns(), ",") + "\n";
    std::fputs(header.c_str(), file);
  }
  return writer;
}

PredictionsWriter::~PredictionsWriter() {
  if (file_ != nullptr) std::fclose(file_);
}

absl::Status PredictionsWriter::Add(const v1::FrameResult& result) {
  for (const v1::VehiclePrediction& p : result.predictions()) {
    absl::StatusOr<PredictionRow> row = RowOf(result, p);
    if (!row.ok()) return row.status();
    const std::string line = format_ == PredictionsFormat::kCsv ? CsvLine(*row) : JsonLine(*row);
    if (std::fwrite(line.data(), 1, line.size(), file_) != line.size()) {
      return absl::DataLossError(
          absl::StrCat("--out: writing '", path_, "' failed: ", std::strerror(errno)));
    }
    ++rows_;
  }
  return absl::OkStatus();
}

absl::Status PredictionsWriter::Close() {
  std::FILE* file = std::exchange(file_, nullptr);
  if (file == nullptr) return absl::OkStatus();
  const bool failed = std::ferror(file) != 0;
  if (std::fclose(file) != 0 || failed) {
    return absl::DataLossError(
        absl::StrCat("--out: writing '", path_, "' failed: ", std::strerror(errno)));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<PredictionRow>> ReadPredictions(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileBytes(path);
  if (!text.ok()) return text.status();
  if (!text->empty() && (*text)[0] == '{') return ReadJsonLines(*text, path);
  return ReadCsv(*text, path);
}

}  // namespace trajpred::client
