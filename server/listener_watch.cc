#include "server/listener_watch.h"

#include <map>
#include <mutex>
#include <utility>

#include "absl/strings/match.h"
#include "grpc/support/log.h"

// gRPC's own stderr writer: exported by libgpr but not declared in its public headers.
void gpr_default_log(gpr_log_func_args* args);

namespace trajpred::server {
namespace {

std::mutex hooks_mu;
std::map<int, std::function<void()>>& Hooks() {
  static auto* const hooks = new std::map<int, std::function<void()>>();
  return *hooks;
}

void Log(gpr_log_func_args* args) {
  gpr_default_log(args);
  if (args->message == nullptr || !absl::StartsWith(args->message, "Failed accept4:")) return;
  if (!absl::StrContains(args->message, "Too many open files")) return;
  std::lock_guard<std::mutex> lock(hooks_mu);
  for (const auto& [id, hook] : Hooks()) hook();
}

}  // namespace

int AddListenerFailureHook(std::function<void()> hook) {
  static std::once_flag once;
  std::call_once(once, [] { gpr_set_log_function(&Log); });
  static int next_id = 0;
  std::lock_guard<std::mutex> lock(hooks_mu);
  Hooks().emplace(++next_id, std::move(hook));
  return next_id;
}

void RemoveListenerFailureHook(int id) {
  std::lock_guard<std::mutex> lock(hooks_mu);
  Hooks().erase(id);
}

}  // namespace trajpred::server
