// The named models a server serves, each watched on disk and hot-swapped (docs/API.md).
//
// Every entry holds an immutable ServedModel behind a shared_ptr: a request takes a snapshot with
// Get() and finishes on those weights however many swaps happen meanwhile. Poll() looks at every
// entry's file (a symlink is followed, so a Kubernetes ConfigMap swap is seen); a changed file is
// read, checked in full by LoadModelFromBytes beside the serving model and swapped in only if it
// passes. A path that is not a regular file (a FIFO would block the reader) or is larger than
// Options::max_file_bytes is refused without being read. A refused file leaves the old model
// serving, is reported to the listener and shown in the entry's status; the same bytes are not
// retried, but any later change is.
//
// Beside the entries, the registry holds the built-in models, which need no file and are always
// ready: constant_velocity. GetOrBuiltIn gives them where a caller may name one (a stream's
// fallback_model); Get, List and the default are the entries alone. Thread-safe.
#ifndef TRAJPRED_SERVER_MODEL_REGISTRY_H_
#define TRAJPRED_SERVER_MODEL_REGISTRY_H_

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/time/time.h"
#include "model/weights/model_file.h"

namespace trajpred::server {

// One loaded, checked version of a named model. Immutable.
struct ServedModel {
  std::string name;
  std::string source_path;
  absl::Time loaded_at;
  LoadedModel model;
};

// The model's trained range, or null when its weights record none.
inline const TrainedRange* RangeOf(const ServedModel& model) {
  return model.model.trained_range ? &*model.model.trained_range : nullptr;
}

// A snapshot of an entry for model info and metrics.
struct ModelStatus {
  std::string name;
  std::string source_path;
  bool is_default = false;
  std::shared_ptr<const ServedModel> current;  // null until a file passed
  int64_t reloads = 0;
  int64_t reload_failures = 0;
  std::string last_error;
  absl::Time last_error_at = absl::InfinitePast();
};

// Told about every load and refusal, from the thread that called Poll().
class ReloadListener {
 public:
  virtual ~ReloadListener() = default;
  // `previous` is null on the first load.
  virtual void OnLoaded(const ServedModel& model, const ServedModel* previous) = 0;
  virtual void OnRefused(absl::string_view name, absl::string_view path,
                         const absl::Status& why) = 0;
};

class ModelRegistry {
 public:
  struct Options {
    // A file modified less than this long ago is left for a later poll: it may still be being
    // written (cp, an editor), and a half-written file would only be refused. Also covers
    // coarse file timestamps (a few ms).
    absl::Duration settle = absl::Milliseconds(100);
    // A weights file larger than this is refused before it is read (--max_weights_bytes).
    int64_t max_file_bytes = int64_t{256} << 20;
  };
  explicit ModelRegistry(ReloadListener* listener = nullptr) : ModelRegistry(Options(), listener) {}
  ModelRegistry(Options options, ReloadListener* listener);
  ModelRegistry(const ModelRegistry&) = delete;
  ModelRegistry& operator=(const ModelRegistry&) = delete;

  // Adds an entry (nothing is read until Poll) whose every version is served in `precision`
  // (model/kernels/isa.h). The first entry added is the default until SetDefault.
  // InvalidArgument for an empty or duplicate name; FailedPrecondition if this CPU cannot run
  // `precision`.
  absl::Status Add(absl::string_view name, absl::string_view path,
                   Precision precision = Precision::kFp32);
  absl::Status SetDefault(absl::string_view name);
  std::string default_name() const;

  // The serving snapshot of `name` ("" = default). NotFound for an unknown name, Unavailable
  // while the entry has no weights that passed the checks.
  absl::StatusOr<std::shared_ptr<const ServedModel>> Get(absl::string_view name) const;
  // Get, except that a name no entry has may be a built-in model's (an entry of the same name
  // takes its place).
  absl::StatusOr<std::shared_ptr<const ServedModel>> GetOrBuiltIn(absl::string_view name) const;

  // Checks every entry's file and swaps in those that changed, have settled (unless
  // `ignore_settle`: at start and on an operator's SIGHUP the files are taken as complete) and
  // pass. Returns how many were swapped in. Calls are serialised; requests never wait for a load.
  int Poll(bool ignore_settle = false);

  std::vector<ModelStatus> List() const;  // sorted by name
  absl::StatusOr<ModelStatus> Status(absl::string_view name) const;
  // True when the default entry serves weights.
  bool DefaultReady() const;

 private:
  // What the resolved target looked like when last read; unchanged means not read again.
  struct FileIdentity {
    uint64_t device = 0;
    uint64_t inode = 0;
    int64_t size = -1;
    int64_t mtime_ns = 0;
    int64_t ctime_ns = 0;
    bool operator==(const FileIdentity&) const = default;
  };
  struct Entry {
    std::string name;
    std::string path;
    Precision precision = Precision::kFp32;
    std::shared_ptr<const ServedModel> current;  // guarded by mu_
    // Poll-thread state (guarded by poll_mu_).
    bool seen = false;
    FileIdentity identity;
    std::string last_bytes_hash;  // of the last bytes read, loaded or refused
    // Guarded by mu_.
    int64_t reloads = 0;
    int64_t reload_failures = 0;
    std::string last_error;
    absl::Time last_error_at = absl::InfinitePast();
  };

  // Returns true when the entry was swapped.
  bool PollEntry(Entry& entry, bool ignore_settle);  // with poll_mu_ held
  void Refuse(Entry& entry, const absl::Status& why);
  ModelStatus StatusOf(const Entry& entry) const;  // with mu_ held

  const Options options_;
  ReloadListener* const listener_;
  const std::shared_ptr<const ServedModel> constant_velocity_;  // the built-in model
  // std::mutex rather than absl::Mutex: Debian's Abseil is not built for TSan, which would
  // then not see these locks. poll_mu_ is taken before mu_.
  std::mutex poll_mu_;
  mutable std::mutex mu_;
  // Guarded by mu_. Entries are never removed, so references stay valid.
  std::map<std::string, std::unique_ptr<Entry>, std::less<>> entries_;
  std::string default_name_;  // guarded by mu_
};

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_MODEL_REGISTRY_H_
