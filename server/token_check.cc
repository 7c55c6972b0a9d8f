#include "server/token_check.h"

#include <sys/stat.h>

#include <cerrno>
#include <cstring>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/time/clock.h"
#include "server/event_log.h"
#include "util/file_io.h"

namespace trajpred::server {
namespace {

// A token file is a few lines; anything larger is not one.
constexpr int64_t kMaxTokenFileBytes = 64 << 10;

bool SameSecret(absl::string_view a, absl::string_view b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

bool SameTime(const timespec& a, const timespec& b) {
  return a.tv_sec == b.tv_sec && a.tv_nsec == b.tv_nsec;
}

}  // namespace

bool TokenCheck::FileVersion::operator==(const FileVersion& o) const {
  return device == o.device && inode == o.inode && size == o.size && SameTime(mtime, o.mtime) &&
         SameTime(ctime, o.ctime);
}

TokenCheck::TokenCheck(std::vector<std::string> tokens)
    : settle_(absl::ZeroDuration()),
      tokens_(std::make_shared<const std::vector<std::string>>(std::move(tokens))) {}

TokenCheck::TokenCheck(std::string path, absl::Duration settle)
    : path_(std::move(path)), settle_(settle) {}

absl::StatusOr<std::unique_ptr<TokenCheck>> TokenCheck::FromFile(std::string path,
                                                                 absl::Duration settle) {
  std::unique_ptr<TokenCheck> check(new TokenCheck(std::move(path), settle));
  absl::StatusOr<std::vector<std::string>> tokens = check->ReadFile(&check->loaded_);
  if (!tokens.ok()) return tokens.status();
  check->tokens_ = std::make_shared<const std::vector<std::string>>(*std::move(tokens));
  return check;
}

absl::StatusOr<std::vector<std::string>> TokenCheck::Parse(absl::string_view text) {
  std::vector<std::string> tokens;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    line = absl::StripAsciiWhitespace(line);
    if (line.empty()) continue;
    for (char c : line) {
      if (!absl::ascii_isgraph(static_cast<unsigned char>(c))) {
        return absl::InvalidArgumentError(
            "holds a token with a space or a character that is not printable ASCII (one token "
            "per line)");
      }
    }
    tokens.emplace_back(line);
  }
  if (tokens.empty()) return absl::InvalidArgumentError("holds no token");
  return tokens;
}

absl::StatusOr<std::vector<std::string>> TokenCheck::ReadFile(FileVersion* version) const {
  auto failed = [this](absl::string_view why) {
    return absl::InvalidArgumentError(absl::StrCat("--auth_token_file ", path_, " ", why));
  };
  struct stat st {};
  if (stat(path_.c_str(), &st) != 0) {
    return failed(absl::StrCat("cannot be read: ", std::strerror(errno)));
  }
  *version = FileVersion{st.st_dev, st.st_ino, st.st_size, st.st_mtim, st.st_ctim};
  absl::StatusOr<std::string> text = ReadFileBytes(path_, kMaxTokenFileBytes);
  if (!text.ok()) return failed(absl::StrCat("cannot be read: ", text.status().message()));
  absl::StatusOr<std::vector<std::string>> tokens = Parse(*text);
  if (!tokens.ok()) return failed(tokens.status().message());
  return tokens;
}

void TokenCheck::Reload(bool ignore_settle) {
  if (path_.empty()) return;
  std::lock_guard<std::mutex> reload_lock(reload_mu_);
  struct stat st {};
  if (stat(path_.c_str(), &st) == 0) {
    const FileVersion now{st.st_dev, st.st_ino, st.st_size, st.st_mtim, st.st_ctim};
    if (now == loaded_) return;
    const absl::Time modified = absl::TimeFromTimespec(st.st_mtim);
    if (!ignore_settle && absl::Now() - modified < settle_) return;
  }
  FileVersion version;
  absl::StatusOr<std::vector<std::string>> tokens = ReadFile(&version);
  if (!tokens.ok()) {
    // Logged once per reason: a missing file is not a line every second.
    if (last_refusal_ != tokens.status().message()) {
      last_refusal_ = std::string(tokens.status().message());
      LogEvent("auth_token_refused",
               {{"file", path_}, {"error", last_refusal_}, {"kept", "the previous tokens"}});
    }
    return;
  }
  loaded_ = version;
  const size_t count = tokens->size();
  bool changed = !last_refusal_.empty();
  last_refusal_.clear();
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (*tokens_ != *tokens) {
      changed = true;
      tokens_ = std::make_shared<const std::vector<std::string>>(*std::move(tokens));
    }
  }
  if (changed) LogEvent("auth_token_reloaded", {{"file", path_}, {"tokens", absl::StrCat(count)}});
}

bool TokenCheck::required() const {
  std::lock_guard<std::mutex> lock(mu_);
  return !tokens_->empty();
}

grpc::Status TokenCheck::Check(const grpc::CallbackServerContext& ctx) const {
  std::shared_ptr<const std::vector<std::string>> tokens;
  {
    std::lock_guard<std::mutex> lock(mu_);
    tokens = tokens_;
  }
  if (tokens->empty()) return grpc::Status::OK;
  const auto& md = ctx.client_metadata();
  auto it = md.find("authorization");
  if (it == md.end()) {
    return grpc::Status(grpc::StatusCode::UNAUTHENTICATED,
                        "this server needs 'authorization: Bearer <token>' metadata");
  }
  const absl::string_view value(it->second.data(), it->second.size());
  bool valid = false;
  if (absl::StartsWith(value, "Bearer ")) {
    // Every token is compared, so the time taken does not say which one came close.
    for (const std::string& token : *tokens) valid |= SameSecret(value.substr(7), token);
  }
  if (!valid) {
    return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "the bearer token is not valid");
  }
  return grpc::Status::OK;
}

grpc::Status CheckBearerToken(const grpc::CallbackServerContext& ctx, const TokenCheck* check) {
  return check == nullptr ? grpc::Status::OK : check->Check(ctx);
}

}  // namespace trajpred::server
