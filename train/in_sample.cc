#include "train/in_sample.h"

#include <nlohmann/json.hpp>
#include <set>
#include <tuple>

#include "absl/status/status.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "model/dataset/provenance.h"

namespace trajpred {
namespace {

std::string SourceKey(const Dataset& data, uint32_t source) {
  if (source >= data.sources.size()) return absl::StrCat("source ", source);
  const DatasetSource& s = data.sources[source];
  return s.sha256.empty() ? s.path : s.sha256;
}

std::string Ranges(const std::set<int32_t>& ids) {
  std::vector<std::string> parts;
  for (auto it = ids.begin(); it != ids.end();) {
    const int32_t first = *it;
    int32_t last = first;
    for (++it; it != ids.end() && *it == last + 1; ++it) last = *it;
    parts.push_back(first == last ? absl::StrCat(first) : absl::StrCat(first, "-", last));
  }
  return absl::StrJoin(parts, ",");
}

absl::StatusOr<std::set<int32_t>> ParseRanges(const std::string& text) {
  std::set<int32_t> ids;
  for (absl::string_view part : absl::StrSplit(text, ',', absl::SkipEmpty())) {
    // A leading '-' is a negative id, so split on the first '-' after it.
    const size_t dash = part.find('-', 1);
    int32_t first, last;
    if (!absl::SimpleAtoi(part.substr(0, dash), &first) ||
        !absl::SimpleAtoi(dash == part.npos ? part : part.substr(dash + 1), &last) ||
        last < first || last - static_cast<int64_t>(first) > 10'000'000) {
      return absl::InvalidArgumentError(absl::StrCat("bad vehicle range '", part, "'"));
    }
    for (int64_t id = first; id <= last; ++id) ids.insert(static_cast<int32_t>(id));
  }
  return ids;
}

}  // namespace

std::string TrainingEgosRecord(const Dataset& data, const std::vector<size_t>& indices) {
  std::map<std::string, std::map<std::string, std::set<int32_t>>> egos;
  for (size_t i : indices) {
    const PieceInfo& p = data.pieces[i];
    egos[SourceKey(data, p.source)][absl::StrCat(p.period)].insert(p.vehicle_id);
  }
  nlohmann::json out = nlohmann::json::object();
  for (const auto& [source, periods] : egos) {
    for (const auto& [period, ids] : periods) out[source][period] = Ranges(ids);
  }
  return out.dump();
}

absl::StatusOr<std::optional<size_t>> CountInSample(
    const std::map<std::string, std::string>& metadata, const Dataset& data,
    const std::vector<size_t>& indices) {
  std::string text;
  if (auto it = metadata.find(kTrainingEgosKey); it != metadata.end()) {
    text = it->second;
  } else if (auto sha = metadata.find("dataset_sha256");
             sha != metadata.end() && sha->second == DatasetSha256(data)) {
    std::vector<size_t> train;
    for (size_t i = 0; i < data.size(); ++i) {
      if (data.pieces[i].split == Split::kTrain) train.push_back(i);
    }
    text = TrainingEgosRecord(data, train);
  } else {
    return std::optional<size_t>();
  }
  auto bad = [](absl::string_view why) {
    return absl::InvalidArgumentError(absl::StrCat("metadata ", kTrainingEgosKey, ": ", why));
  };
  const nlohmann::json record = nlohmann::json::parse(text, nullptr, false);
  if (!record.is_object()) return bad("not a JSON object");
  std::set<std::tuple<std::string, int32_t, int32_t>> seen;
  for (const auto& [source, periods] : record.items()) {
    if (!periods.is_object()) return bad(absl::StrCat("source '", source, "' is not an object"));
    for (const auto& [period_text, ids_text] : periods.items()) {
      int32_t period;
      if (!absl::SimpleAtoi(period_text, &period) || !ids_text.is_string()) {
        return bad(absl::StrCat("bad period '", period_text, "'"));
      }
      absl::StatusOr<std::set<int32_t>> ids = ParseRanges(ids_text.get<std::string>());
      if (!ids.ok()) return bad(ids.status().message());
      for (int32_t id : *ids) seen.emplace(source, period, id);
    }
  }
  size_t count = 0;
  for (size_t i : indices) {
    const PieceInfo& p = data.pieces[i];
    count += seen.count({SourceKey(data, p.source), p.period, p.vehicle_id});
  }
  return std::optional<size_t>(count);
}

std::string InSampleMessage(const std::string& weights, const std::optional<size_t>& in_sample,
                            size_t total, const std::string& what) {
  if (!in_sample) {
    return absl::StrCat("note: ", weights,
                        " records neither its training egos nor this dataset as its own, so "
                        "whether these ",
                        what, " are held out cannot be told\n");
  }
  if (*in_sample == 0) return "";
  return absl::StrCat("warning: ", *in_sample, " of the ", total, " ", what, " have an ego that ",
                      weights, " was trained on: for them the result is in-sample, not held out\n");
}

}  // namespace trajpred
