#include "server/model_registry.h"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <utility>

#include "absl/strings/str_cat.h"
#include "model/core/architecture.h"
#include "model/core/predictor.h"
#include "model/weights/safetensors.h"
#include "model/weights/sha256.h"
#include "util/file_io.h"

namespace trajpred::server {
namespace {

int64_t Nanos(const struct timespec& ts) {
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

std::shared_ptr<const ServedModel> BuiltInConstantVelocity() {
  auto cv = std::make_shared<ServedModel>();
  cv->name = std::string(ArchitectureName(Architecture::kConstantVelocity));
  cv->source_path = "(built in)";
  cv->loaded_at = absl::Now();
  cv->model.architecture = Architecture::kConstantVelocity;
  cv->model.predictor = MakeConstantVelocityPredictor();
  cv->model.version = "builtin";
  return cv;
}

}  // namespace

ModelRegistry::ModelRegistry(Options options, ReloadListener* listener)
    : options_(options), listener_(listener), constant_velocity_(BuiltInConstantVelocity()) {}

absl::Status ModelRegistry::Add(absl::string_view name, absl::string_view path,
                                Precision precision) {
  if (name.empty()) return absl::InvalidArgumentError("a model needs a name (NAME=PATH)");
  if (path.empty())
    return absl::InvalidArgumentError(absl::StrCat("model '", name, "' has no path"));
  if (!PrecisionSupported(precision)) {
    return absl::FailedPreconditionError(absl::StrCat(
        "model '", name, "' asks for ", PrecisionName(precision),
        ", which needs a CPU with AVX-512F, AVX512BW and AVX512_BF16; this one lacks them"));
  }
  std::lock_guard<std::mutex> lock(mu_);
  if (entries_.count(name) > 0) {
    return absl::InvalidArgumentError(absl::StrCat("model '", name, "' is given twice"));
  }
  auto entry = std::make_unique<Entry>();
  entry->name = std::string(name);
  entry->path = std::string(path);
  entry->precision = precision;
  entries_.emplace(entry->name, std::move(entry));
  if (default_name_.empty()) default_name_ = std::string(name);
  return absl::OkStatus();
}

absl::Status ModelRegistry::SetDefault(absl::string_view name) {
  std::lock_guard<std::mutex> lock(mu_);
  if (entries_.count(name) == 0) {
    return absl::InvalidArgumentError(absl::StrCat("default model '", name, "' is not a --model"));
  }
  default_name_ = std::string(name);
  return absl::OkStatus();
}

std::string ModelRegistry::default_name() const {
  std::lock_guard<std::mutex> lock(mu_);
  return default_name_;
}

absl::StatusOr<std::shared_ptr<const ServedModel>> ModelRegistry::Get(
    absl::string_view name) const {
  std::lock_guard<std::mutex> lock(mu_);
  const absl::string_view key = name.empty() ? absl::string_view(default_name_) : name;
  auto it = entries_.find(key);
  if (it == entries_.end()) {
    if (entries_.empty()) return absl::UnavailableError("the server has no models configured");
    std::string names;
    for (const auto& [n, e] : entries_) absl::StrAppend(&names, names.empty() ? "" : ", ", n);
    return absl::NotFoundError(absl::StrCat("no model named '", name, "' (serving: ", names, ")"));
  }
  if (it->second->current == nullptr) {
    return absl::UnavailableError(absl::StrCat("model '", key, "' has no weights loaded yet",
                                               it->second->last_error.empty() ? "" : ": ",
                                               it->second->last_error));
  }
  return it->second->current;
}

absl::StatusOr<std::shared_ptr<const ServedModel>> ModelRegistry::GetOrBuiltIn(
    absl::string_view name) const {
  absl::StatusOr<std::shared_ptr<const ServedModel>> model = Get(name);
  if (!model.ok() && model.status().code() == absl::StatusCode::kNotFound &&
      name == constant_velocity_->name) {
    return constant_velocity_;
  }
  return model;
}

int ModelRegistry::Poll(bool ignore_settle) {
  std::lock_guard<std::mutex> poll_lock(poll_mu_);
  std::vector<Entry*> entries;
  {
    std::lock_guard<std::mutex> lock(mu_);
    for (auto& [name, entry] : entries_) entries.push_back(entry.get());
  }
  int swapped = 0;
  for (Entry* entry : entries) swapped += PollEntry(*entry, ignore_settle) ? 1 : 0;
  return swapped;
}

bool ModelRegistry::PollEntry(Entry& entry, bool ignore_settle) {
  struct stat st;
  if (stat(entry.path.c_str(), &st) != 0) {
    const std::string why = absl::StrCat(entry.path, ": ", std::strerror(errno));
    if (entry.last_bytes_hash != why) {  // report a missing file once, not every poll
      entry.last_bytes_hash = why;
      entry.seen = false;
      Refuse(entry, absl::NotFoundError(why));
    }
    return false;
  }
  const FileIdentity identity{static_cast<uint64_t>(st.st_dev), static_cast<uint64_t>(st.st_ino),
                              static_cast<int64_t>(st.st_size), Nanos(st.st_mtim),
                              Nanos(st.st_ctim)};
  if (entry.seen && identity == entry.identity) return false;
  if (!ignore_settle &&
      absl::Now() - absl::FromUnixNanos(std::max(identity.mtime_ns, identity.ctime_ns)) <
          options_.settle) {
    return false;  // still being written, perhaps: the next poll looks again
  }
  // Judged from the stat alone: reading a FIFO blocks, and a huge file costs its size in memory.
  std::string unreadable;
  if (!S_ISREG(st.st_mode)) {
    unreadable = absl::StrCat(entry.path, ": not a regular file (weights must be a file)");
  } else if (identity.size > options_.max_file_bytes) {
    unreadable = absl::StrCat(entry.path, ": ", identity.size, " bytes is more than the limit of ",
                              options_.max_file_bytes, " (--max_weights_bytes)");
  }
  if (!unreadable.empty()) {
    entry.seen = true;
    entry.identity = identity;
    if (entry.last_bytes_hash != unreadable) {
      entry.last_bytes_hash = unreadable;
      Refuse(entry, absl::InvalidArgumentError(unreadable));
    }
    return false;
  }
  absl::StatusOr<std::string> bytes = ReadFileBytes(entry.path, options_.max_file_bytes);
  if (!bytes.ok()) {
    const std::string why(bytes.status().message());
    if (entry.last_bytes_hash != why) {
      entry.last_bytes_hash = why;
      Refuse(entry, bytes.status());
    }
    entry.seen = false;
    return false;
  }
  // A write during the read: judge the file when it is quiet again.
  struct stat after;
  if (stat(entry.path.c_str(), &after) != 0 || after.st_ino != st.st_ino ||
      after.st_size != st.st_size || Nanos(after.st_mtim) != identity.mtime_ns) {
    return false;
  }
  entry.seen = true;
  entry.identity = identity;
  const std::string hash = Sha256Hex(*bytes);
  if (hash == entry.last_bytes_hash) return false;  // these bytes were already judged
  entry.last_bytes_hash = hash;
  std::shared_ptr<const ServedModel> previous;
  {
    std::lock_guard<std::mutex> lock(mu_);
    previous = entry.current;
  }
  if (previous != nullptr && previous->model.version == hash) return false;

  absl::StatusOr<LoadedModel> loaded = LoadModelFromBytes(*std::move(bytes), entry.precision);
  if (!loaded.ok()) {
    Refuse(entry, absl::Status(loaded.status().code(),
                               absl::StrCat(entry.path, ": ", loaded.status().message())));
    return false;
  }
  if (previous != nullptr && loaded->architecture != previous->model.architecture) {
    Refuse(entry, absl::InvalidArgumentError(absl::StrCat(
                      entry.path, ": architecture ", ArchitectureName(loaded->architecture),
                      " differs from the served ", ArchitectureName(previous->model.architecture),
                      "; a model name keeps its architecture (serve it under another name)")));
    return false;
  }
  auto next = std::make_shared<ServedModel>(
      ServedModel{entry.name, entry.path, absl::Now(), *std::move(loaded)});
  {
    std::lock_guard<std::mutex> lock(mu_);
    entry.current = next;
    ++entry.reloads;
  }
  if (listener_ != nullptr) listener_->OnLoaded(*next, previous.get());
  return true;
}

void ModelRegistry::Refuse(Entry& entry, const absl::Status& why) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    ++entry.reload_failures;
    entry.last_error = std::string(why.message());
    entry.last_error_at = absl::Now();
  }
  if (listener_ != nullptr) listener_->OnRefused(entry.name, entry.path, why);
}

ModelStatus ModelRegistry::StatusOf(const Entry& entry) const {
  ModelStatus s;
  s.name = entry.name;
  s.source_path = entry.path;
  s.is_default = entry.name == default_name_;
  s.current = entry.current;
  s.reloads = entry.reloads;
  s.reload_failures = entry.reload_failures;
  s.last_error = entry.last_error;
  s.last_error_at = entry.last_error_at;
  return s;
}

std::vector<ModelStatus> ModelRegistry::List() const {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<ModelStatus> out;
  for (const auto& [name, entry] : entries_) out.push_back(StatusOf(*entry));
  return out;
}

absl::StatusOr<ModelStatus> ModelRegistry::Status(absl::string_view name) const {
  std::lock_guard<std::mutex> lock(mu_);
  const absl::string_view key = name.empty() ? absl::string_view(default_name_) : name;
  auto it = entries_.find(key);
  if (it == entries_.end()) return absl::NotFoundError(absl::StrCat("no model named '", name, "'"));
  return StatusOf(*it->second);
}

bool ModelRegistry::DefaultReady() const {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = entries_.find(default_name_);
  return it != entries_.end() && it->second->current != nullptr;
}

}  // namespace trajpred::server
