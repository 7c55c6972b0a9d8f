// The bearer tokens the trajpred.v1 services accept, shared by them and replaceable while calls
// are checked against them: a token file rewritten (a rotation, a revocation) takes effect at
// the next Reload, without a restart.
//
// A token file holds one token per line (surrounding whitespace and blank lines ignored), so
// that a rotation can accept the old and the new token while clients move, then the new only.
//
//   absl::StatusOr<std::unique_ptr<TokenCheck>> check = TokenCheck::FromFile(path, settle);
//   grpc::Status s = (*check)->Check(ctx);   // in every call
//   (*check)->Reload(/*ignore_settle=*/false);  // on every reload poll
//
// Thread-safe.
#ifndef TRAJPRED_SERVER_TOKEN_CHECK_H_
#define TRAJPRED_SERVER_TOKEN_CHECK_H_

#include <sys/types.h>

#include <ctime>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/time/time.h"
#include "grpcpp/grpcpp.h"

namespace trajpred::server {

class TokenCheck {
 public:
  // Accepts exactly `tokens`; none: every call passes. Never reloads.
  explicit TokenCheck(std::vector<std::string> tokens = {});

  // The tokens of the file at `path`, reloaded by Reload. A file that cannot be read or holds no
  // valid token is an error naming the flag (--auth_token_file) and the path.
  static absl::StatusOr<std::unique_ptr<TokenCheck>> FromFile(std::string path,
                                                              absl::Duration settle);

  // The tokens of a token file's text; InvalidArgument when there is none, or when one holds a
  // character other than printable ASCII (it could not be sent in a header).
  static absl::StatusOr<std::vector<std::string>> Parse(absl::string_view text);

  // Re-reads the file when it changed since the last read (a symlink is followed) and, unless
  // `ignore_settle`, was not modified within the settle time (it may be half-written). New
  // tokens replace the old at once and are logged (auth_token_reloaded, without the tokens); a
  // file that cannot be used leaves the old tokens in force and is logged once
  // (auth_token_refused). No-op without a file.
  void Reload(bool ignore_settle);

  // True when calls need a token.
  bool required() const;

  // OK when no token is required or the call carries "authorization: Bearer <token>" for one of
  // the tokens, compared in constant time so that a token cannot be guessed byte by byte from
  // timings; UNAUTHENTICATED saying what is missing otherwise.
  grpc::Status Check(const grpc::CallbackServerContext& ctx) const;

 private:
  // What identifies one version of the file (a rewrite, a rename over it or a symlink swap
  // changes it).
  struct FileVersion {
    dev_t device = 0;
    ino_t inode = 0;
    off_t size = -1;
    timespec mtime{};
    timespec ctime{};
    bool operator==(const FileVersion& o) const;
  };

  TokenCheck(std::string path, absl::Duration settle);
  // Reads and parses the file; its version in *version.
  absl::StatusOr<std::vector<std::string>> ReadFile(FileVersion* version) const;

  const std::string path_;  // empty: no file
  const absl::Duration settle_;
  mutable std::mutex mu_;
  std::shared_ptr<const std::vector<std::string>> tokens_;  // guarded by mu_
  // Reload's own state: one Reload at a time.
  std::mutex reload_mu_;
  FileVersion loaded_;        // guarded by reload_mu_
  std::string last_refusal_;  // guarded by reload_mu_
};

// OK when `check` is null (no token configured), else check->Check(ctx).
grpc::Status CheckBearerToken(const grpc::CallbackServerContext& ctx, const TokenCheck* check);

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_TOKEN_CHECK_H_
