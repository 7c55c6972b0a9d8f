#include "server/rpc_common.h"

#include <string>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"

namespace trajpred::server {

void FillModelRef(const ServedModel& model, trajpred::v1::ModelRef* ref) {
  ref->set_name(model.name);
  ref->set_version(model.model.version);
  ref->set_architecture(std::string(ArchitectureName(model.model.architecture)));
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
