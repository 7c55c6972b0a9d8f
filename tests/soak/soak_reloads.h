// The soak's reload pressure on the server: the served weights file replaced every interval (a
// new file written beside it and renamed over it), alternating two valid files of the served
// architecture and, every `bad_every`-th time, a file the server must refuse while the old
// weights keep serving (truncated, another architecture, not safetensors at all); and bursts of
// SIGHUP (reload now) to the server.
#ifndef TRAJPRED_TESTS_SOAK_SOAK_RELOADS_H_
#define TRAJPRED_TESTS_SOAK_SOAK_RELOADS_H_

#include <sys/types.h>

#include <atomic>
#include <cstdint>
#include <set>
#include <string>
#include <thread>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "tests/soak/soak_tally.h"

namespace trajpred::soak {

struct ReloadOptions {
  std::string served_path;  // the file the server serves; written at Create
  absl::Duration replace_interval = absl::Seconds(1);
  int bad_every = 5;  // 0: never a bad file
  absl::Duration sighup_interval = absl::Seconds(2);
  int sighup_burst = 20;
};

class Reloads {
 public:
  // Writes the first valid file at served_path. Errors name the path.
  static absl::StatusOr<std::unique_ptr<Reloads>> Create(ReloadOptions options);
  ~Reloads();  // Stop()

  // SHA-256 of the two valid files: the only versions the server may answer from.
  std::set<std::string> valid_versions() const { return {version_a_, version_b_}; }

  // Starts replacing the file and signalling `server`; a failed write goes to `tally`.
  void Start(pid_t server, Tally* tally);
  void Stop();

  int64_t good_written() const { return good_written_; }
  int64_t bad_written() const { return bad_written_; }
  int64_t sighups_sent() const { return sighups_sent_; }
  int64_t sighup_bursts() const { return sighup_bursts_; }

 private:
  explicit Reloads(ReloadOptions options) : options_(std::move(options)) {}
  void Replacer(Tally* tally);
  void Storm(pid_t server);
  // Sleeps up to `d`; false once Stop() was called.
  bool Sleep(absl::Duration d) const;

  const ReloadOptions options_;
  std::string file_a_, file_b_, version_a_, version_b_;
  std::string bad_files_[3];
  std::atomic<bool> stop_{false};
  std::atomic<int64_t> good_written_{0}, bad_written_{0}, sighups_sent_{0}, sighup_bursts_{0};
  std::thread replacer_, storm_;
};

}  // namespace trajpred::soak

#endif  // TRAJPRED_TESTS_SOAK_SOAK_RELOADS_H_
