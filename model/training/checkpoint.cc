#include "model/training/checkpoint.h"

#include <cmath>
#include <limits>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "model/training/param_tensors.h"
#include "model/weights/safetensors.h"
#include "util/file_io.h"

namespace trajpred {
namespace {

constexpr const char* kKind = "trajpred training checkpoint";

// The history is kept in the header, a line of at most 307 bytes per epoch (the epoch and 12
// numbers printed to round-trip): the 100,000 epochs the trainer allows need up to 31 MB.
constexpr size_t kMaxCheckpointHeaderBytes = 64 << 20;

void PutAll(TensorMap& out, const std::string& prefix, const ModelParams<float>& p) {
  for (const ParamTensor<const float>& t : ParamTensorsOf(p)) {
    out[prefix + t.name] = Tensor{{t.size}, std::vector<float>(t.data, t.data + t.size)};
  }
}

absl::Status GetAll(const TensorMap& in, const std::string& prefix, ModelParams<float>& p) {
  for (ParamTensor<float>& t : ParamTensorsOf(p)) {
    auto it = in.find(prefix + t.name);
    if (it == in.end())
      return absl::InvalidArgumentError(absl::StrCat("no tensor ", prefix, t.name));
    if (static_cast<Eigen::Index>(it->second.data.size()) != t.size) {
      return absl::InvalidArgumentError(absl::StrCat("tensor ", prefix, t.name, " has ",
                                                     it->second.data.size(), " values, expected ",
                                                     t.size));
    }
    std::copy(it->second.data.begin(), it->second.data.end(), t.data);
  }
  return absl::OkStatus();
}

// One line per epoch: "epoch,loss,seconds[,test1..test5][:val1,..,val5]", doubles printed to
// round-trip.
std::string HistoryText(const std::vector<EpochRecord>& history) {
  std::vector<std::string> lines;
  for (const EpochRecord& r : history) {
    std::string line = absl::StrFormat("%d,%.17g,%.17g", r.epoch, r.train_loss, r.seconds);
    if (r.test_rmse) {
      for (double v : *r.test_rmse) absl::StrAppendFormat(&line, ",%.17g", v);
    }
    if (r.validation_rmse) {
      absl::StrAppendFormat(&line, ":%s",
                            absl::StrJoin(*r.validation_rmse, ",", [](std::string* out, double v) {
                              absl::StrAppendFormat(out, "%.17g", v);
                            }));
    }
    lines.push_back(line);
  }
  return absl::StrJoin(lines, ";");
}

bool ParseRmse(const std::vector<std::string>& fields, size_t first,
               std::array<double, kHorizons>& out) {
  for (int h = 0; h < kHorizons; ++h) {
    if (!absl::SimpleAtod(fields[first + h], &out[h])) return false;
  }
  return true;
}

absl::StatusOr<std::vector<EpochRecord>> ParseHistory(const std::string& text) {
  std::vector<EpochRecord> out;
  if (text.empty()) return out;
  for (absl::string_view line : absl::StrSplit(text, ';')) {
    std::vector<std::string> parts = absl::StrSplit(line, absl::MaxSplits(':', 1));
    std::vector<std::string> f = absl::StrSplit(parts[0], ',');
    EpochRecord r;
    bool ok = (f.size() == 3 || f.size() == 3 + kHorizons) && absl::SimpleAtoi(f[0], &r.epoch) &&
              absl::SimpleAtod(f[1], &r.train_loss) && absl::SimpleAtod(f[2], &r.seconds);
    if (ok && f.size() > 3) ok = ParseRmse(f, 3, r.test_rmse.emplace());
    if (ok && parts.size() > 1) {
      std::vector<std::string> v = absl::StrSplit(parts[1], ',');
      ok = v.size() == kHorizons && ParseRmse(v, 0, r.validation_rmse.emplace());
    }
    if (!ok) return absl::InvalidArgumentError(absl::StrCat("bad history line '", line, "'"));
    out.push_back(r);
  }
  return out;
}

}  // namespace

absl::Status SaveCheckpoint(const std::string& path, const Checkpoint& c) {
  SafetensorsContents contents;
  PutAll(contents.tensors, "param/", c.params);
  PutAll(contents.tensors, "adam_m/", c.adam_m);
  PutAll(contents.tensors, "adam_v/", c.adam_v);
  if (c.best) PutAll(contents.tensors, "best/", *c.best);
  contents.metadata = c.run;
  contents.metadata["kind"] = kKind;
  contents.metadata["adam_steps"] = absl::StrCat(c.adam_steps);
  contents.metadata["history"] = HistoryText(c.history);
  return WriteFileAtomically(path, SerializeSafetensors(contents));
}

absl::StatusOr<Checkpoint> LoadCheckpoint(const std::string& path, const ModelParams<float>& like) {
  auto fail = [&](const absl::Status& s) {
    return absl::InvalidArgumentError(absl::StrCat("checkpoint '", path, "': ", s.message()));
  };
  absl::StatusOr<std::string> bytes = ReadFileBytes(path);
  if (!bytes.ok()) return bytes.status();
  absl::StatusOr<SafetensorsContents> contents =
      ParseSafetensors(*bytes, {.max_header_bytes = kMaxCheckpointHeaderBytes});
  if (!contents.ok()) return fail(contents.status());
  std::map<std::string, std::string>& meta = contents->metadata;
  if (meta["kind"] != kKind) return fail(absl::InvalidArgumentError("not a training checkpoint"));
  Checkpoint c;
  c.params = like;
  c.adam_m = like;
  c.adam_v = like;
  for (auto [prefix, target] : {std::pair{"param/", &c.params}, std::pair{"adam_m/", &c.adam_m},
                                std::pair{"adam_v/", &c.adam_v}}) {
    if (absl::Status s = GetAll(contents->tensors, prefix, *target); !s.ok()) return fail(s);
  }
  if (contents->tensors.lower_bound("best/") != contents->tensors.end() &&
      contents->tensors.lower_bound("best/")->first.starts_with("best/")) {
    c.best = like;
    if (absl::Status s = GetAll(contents->tensors, "best/", *c.best); !s.ok()) return fail(s);
  }
  if (!absl::SimpleAtoi(meta["adam_steps"], &c.adam_steps) || c.adam_steps < 0) {
    return fail(absl::InvalidArgumentError("bad adam_steps"));
  }
  absl::StatusOr<std::vector<EpochRecord>> history = ParseHistory(meta["history"]);
  if (!history.ok()) return fail(history.status());
  c.history = *std::move(history);
  meta.erase("kind");
  meta.erase("adam_steps");
  meta.erase("history");
  c.run = std::move(meta);
  return c;
}

}  // namespace trajpred
