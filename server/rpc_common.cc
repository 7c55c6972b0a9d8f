#include "server/rpc_common.h"

#include <string>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"

namespace trajpred::server {
namespace {

bool SameSecret(absl::string_view a, absl::string_view b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

}  // namespace

void FillModelRef(const ServedModel& model, trajpred::v1::ModelRef* ref) {
  ref->set_name(model.name);
  ref->set_version(model.model.version);
  ref->set_architecture(std::string(ArchitectureName(model.model.architecture)));
}

grpc::Status CheckBearerToken(const grpc::CallbackServerContext& ctx,
                              absl::string_view bearer_token) {
  if (bearer_token.empty()) return grpc::Status::OK;
  const auto& md = ctx.client_metadata();
  auto it = md.find("authorization");
  if (it == md.end()) {
    return grpc::Status(grpc::StatusCode::UNAUTHENTICATED,
                        "this server needs 'authorization: Bearer <token>' metadata");
  }
  const absl::string_view value(it->second.data(), it->second.size());
  if (!absl::StartsWith(value, "Bearer ") || !SameSecret(value.substr(7), bearer_token)) {
    return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "the bearer token is not valid");
  }
  return grpc::Status::OK;
}

std::string ShortenForEcho(absl::string_view text, size_t max_bytes) {
  if (text.size() <= max_bytes) return std::string(text);
  size_t cut = max_bytes;
  // Back off continuation bytes (10xxxxxx) so that no character is cut in two.
  while (cut > 0 && (static_cast<unsigned char>(text[cut]) & 0xC0) == 0x80) --cut;
  return absl::StrCat(text.substr(0, cut), "\u2026(", text.size(), " bytes)");
}

grpc::Status ToGrpcStatus(const absl::Status& s, absl::string_view client_text) {
  if (s.ok()) return grpc::Status::OK;
  std::string message(s.message());
  if (client_text.size() > 64 && absl::StrContains(message, client_text)) {
    message = absl::StrReplaceAll(message, {{client_text, ShortenForEcho(client_text)}});
  }
  if (message.size() > kMaxStatusMessageBytes) {
    message = ShortenForEcho(message, kMaxStatusMessageBytes - 32);
  }
  return grpc::Status(static_cast<grpc::StatusCode>(s.code()), std::move(message));
}

}  // namespace trajpred::server
