#include "tests/soak/soak_reloads.h"

#include <signal.h>

#include <chrono>
#include <memory>
#include <utility>

#include "absl/strings/str_cat.h"
#include "model/core/model_params.h"
#include "model/weights/model_file.h"
#include "model/weights/sha256.h"
#include "util/file_io.h"

namespace trajpred::soak {

absl::StatusOr<std::unique_ptr<Reloads>> Reloads::Create(ReloadOptions options) {
  std::unique_ptr<Reloads> r(new Reloads(std::move(options)));
  r->file_a_ = SerializeModel(InitParams(Architecture::kCnnLstm, 1),
                              {{"seed", "1"}, {"note", "soak weights A, untrained"}});
  r->file_b_ = SerializeModel(InitParams(Architecture::kCnnLstm, 2),
                              {{"seed", "2"}, {"note", "soak weights B, untrained"}});
  r->version_a_ = Sha256Hex(r->file_a_);
  r->version_b_ = Sha256Hex(r->file_b_);
  r->bad_files_[0] = r->file_a_.substr(0, r->file_a_.size() / 2);
  r->bad_files_[1] = SerializeModel(InitParams(Architecture::kVanillaLstm, 3),
                                    {{"note", "the wrong architecture for this model name"}});
  r->bad_files_[2] = "not a safetensors file\n";
  if (absl::Status s = WriteFileAtomically(r->options_.served_path, r->file_a_); !s.ok()) {
    return s;
  }
  return r;
}

Reloads::~Reloads() { Stop(); }

void Reloads::Start(pid_t server, Tally* tally) {
  replacer_ = std::thread([this, tally] { Replacer(tally); });
  storm_ = std::thread([this, server] { Storm(server); });
}

void Reloads::Stop() {
  stop_ = true;
  if (replacer_.joinable()) replacer_.join();
  if (storm_.joinable()) storm_.join();
}

bool Reloads::Sleep(absl::Duration d) const {
  const absl::Time until = absl::Now() + d;
  while (!stop_) {
    const absl::Duration left = until - absl::Now();
    if (left <= absl::ZeroDuration()) return true;
    absl::SleepFor(std::min(left, absl::Milliseconds(50)));
  }
  return false;
}

void Reloads::Replacer(Tally* tally) {
  for (int64_t n = 1; Sleep(options_.replace_interval); ++n) {
    const bool bad = options_.bad_every > 0 && n % options_.bad_every == 0;
    const std::string& bytes = bad ? bad_files_[(n / options_.bad_every) % 3]
                                   : (good_written_ % 2 == 0 ? file_b_ : file_a_);
    if (absl::Status s = WriteFileAtomically(options_.served_path, bytes); !s.ok()) {
      tally->Fail("weights replacement", std::string(s.message()));
      continue;
    }
    (bad ? bad_written_ : good_written_)++;
  }
}

void Reloads::Storm(pid_t server) {
  while (Sleep(options_.sighup_interval)) {
    for (int i = 0; i < options_.sighup_burst && !stop_; ++i) {
      if (kill(server, SIGHUP) == 0) sighups_sent_++;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    sighup_bursts_++;
  }
}

}  // namespace trajpred::soak
