#include "server/unary_call.h"

#include <chrono>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "absl/time/clock.h"
#include "grpcpp/impl/codegen/proto_utils.h"
#include "grpcpp/support/proto_buffer_reader.h"
#include "server/protobuf_log.h"
#include "server/rpc_common.h"

namespace trajpred::server {
namespace {

// Protobuf's reason for a failed parse, in a few words: "field trajpred.v1.PredictRequest.model
// is not valid UTF-8" from its long UTF-8 message, else the message itself (shortened).
std::string WhyNotParsed(absl::string_view logged) {
  constexpr absl::string_view kUtf8 = "String field '";
  if (const size_t at = logged.find(kUtf8); at != absl::string_view::npos) {
    const absl::string_view rest = logged.substr(at + kUtf8.size());
    const size_t end = rest.find('\'');
    if (end != absl::string_view::npos) {
      return absl::StrCat("field ", rest.substr(0, end), " is not valid UTF-8");
    }
  }
  if (logged.empty()) return "malformed protobuf wire format";
  return ShortenForEcho(logged, 200);
}

}  // namespace

UnaryCall::UnaryCall(UnaryCallSet* set, Method method, grpc::CallbackServerContext* ctx,
                     grpc::ByteBuffer* response)
    : set_(set),
      method_(method),
      start_(absl::Now()),
      peer_(ctx->peer()),
      response_(response),
      ctx_(ctx) {}

grpc::Status UnaryCall::ParseInto(const grpc::ByteBuffer& request,
                                  google::protobuf::MessageLite* message) {
  grpc::ByteBuffer bytes(request);  // shares the slices; the reader needs a mutable buffer
  grpc::ProtoBufferReader reader(&bytes);
  bool parsed = false;
  std::string logged;
  {
    ProtobufLogCapture capture;
    parsed = reader.status().ok() && message->ParseFromZeroCopyStream(&reader);
    logged = capture.first();
  }
  if (parsed) return grpc::Status::OK;
  return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                      absl::StrCat("the request body is not a valid ", message->GetTypeName(), ": ",
                                   WhyNotParsed(logged)));
}

bool UnaryCall::Claim() {
  if (claimed_.exchange(true)) return false;
  set_->Claimed(this);
  return true;
}

void UnaryCall::Finish(const grpc::Status& status, const google::protobuf::MessageLite* response) {
  grpc::Status sent = status;
  if (status.ok() && response != nullptr) {
    bool own_buffer = false;
    grpc::ByteBuffer bytes;
    sent = grpc::SerializationTraits<google::protobuf::MessageLite>::Serialize(*response, &bytes,
                                                                               &own_buffer);
    if (sent.ok()) response_->Swap(&bytes);
  }
  set_->Finished(*this, sent);
  grpc::ServerUnaryReactor::Finish(sent);
}

void UnaryCall::OnCancel() { cancelled_.store(true); }

void UnaryCall::CancelUnsent() {
  // gRPC runs this reactor's OnDone on its executor, never inside TryCancel, so the lock cannot
  // be taken twice on one thread.
  std::lock_guard<std::mutex> lock(ctx_mu_);
  if (ctx_ != nullptr) ctx_->TryCancel();
}

void UnaryCall::OnDone() {
  {
    std::lock_guard<std::mutex> lock(ctx_mu_);
    ctx_ = nullptr;
  }
  set_->Done(*this);
  // The last reference may be this one: nothing of the call is touched after the reset.
  std::shared_ptr<UnaryCall> self = std::move(self_);
  self.reset();
}

UnaryCallSet::UnaryCallSet(Metrics* metrics, Options options, FinishedHook finished)
    : metrics_(metrics),
      options_(options),
      finished_hook_(std::move(finished)),
      send_timer_([this] { CancelLateSends(); }) {}

UnaryCallSet::~UnaryCallSet() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  unsent_changed_.notify_all();
  send_timer_.join();
}

std::shared_ptr<UnaryCall> UnaryCallSet::Begin(Method method, grpc::CallbackServerContext* ctx,
                                               grpc::ByteBuffer* response) {
  auto call = std::make_shared<UnaryCall>(this, method, ctx, response);
  call->self_ = call;
  started_.fetch_add(1);
  in_flight_.fetch_add(1);
  metrics_->AddCallsInFlight(1);
  std::lock_guard<std::mutex> lock(mu_);
  unclaimed_.insert(call.get());
  return call;
}

void UnaryCallSet::Claimed(UnaryCall* call) {
  std::lock_guard<std::mutex> lock(mu_);
  unclaimed_.erase(call);
  if (unclaimed_.empty()) all_claimed_.notify_all();
}

grpc::Status UnaryCallSet::CheckConnection(const UnaryCall& call) {
  int unsent = 0;
  {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = unsent_by_peer_.find(call.peer());
    if (it != unsent_by_peer_.end()) unsent = it->second;
  }
  if (unsent < options_.max_undelivered_per_connection) return grpc::Status::OK;
  return grpc::Status(
      grpc::StatusCode::RESOURCE_EXHAUSTED,
      absl::StrCat("the server holds ", unsent,
                   " answers on this connection that it cannot send because its client is not "
                   "reading them (the HTTP/2 window is closed), its limit "
                   "(--max_undelivered_per_connection); read the answers before calling again"));
}

void UnaryCallSet::Finished(UnaryCall& call, const grpc::Status& status) {
  finished_hook_(call.method(), call.start(), status);
  finished_.fetch_add(1);
  in_flight_.fetch_sub(1);
  metrics_->AddCallsInFlight(-1);
  metrics_->AddCallsUndelivered(1);
  bool first = false;
  {
    std::lock_guard<std::mutex> lock(mu_);
    ++unsent_by_peer_[call.peer()];
    call.send_deadline_ = absl::Now() + options_.send_timeout;
    first = unsent_.empty();
    call.unsent_at_ = unsent_.insert(unsent_.end(), &call);
    call.waiting_to_send_ = true;
  }
  if (first) unsent_changed_.notify_all();
}

void UnaryCallSet::Done(UnaryCall& call) {
  metrics_->AddCallsUndelivered(-1);
  std::lock_guard<std::mutex> lock(mu_);
  if (call.waiting_to_send_) unsent_.erase(call.unsent_at_);
  auto it = unsent_by_peer_.find(call.peer());
  if (--it->second == 0) unsent_by_peer_.erase(it);
}

void UnaryCallSet::CancelLateSends() {
  std::unique_lock<std::mutex> lock(mu_);
  while (!stopping_) {
    if (unsent_.empty()) {
      unsent_changed_.wait(lock);
      continue;
    }
    const absl::Time now = absl::Now();
    if (unsent_.front()->send_deadline_ > now) {
      unsent_changed_.wait_until(lock, absl::ToChronoTime(unsent_.front()->send_deadline_));
      continue;
    }
    // A call waiting to send is not done, so gRPC still holds it and self_ is set.
    std::vector<std::shared_ptr<UnaryCall>> late;
    while (!unsent_.empty() && unsent_.front()->send_deadline_ <= now) {
      UnaryCall* call = unsent_.front();
      call->waiting_to_send_ = false;
      unsent_.pop_front();
      late.push_back(call->self_);
    }
    lock.unlock();
    for (const std::shared_ptr<UnaryCall>& call : late) {
      call->CancelUnsent();
      metrics_->RecordSendTimeout();
    }
    late.clear();  // may destroy calls gRPC was done with meanwhile: outside the lock
    lock.lock();
  }
}

bool UnaryCallSet::AwaitUnclaimed(absl::Time deadline) {
  std::unique_lock<std::mutex> lock(mu_);
  return all_claimed_.wait_until(lock, absl::ToChronoTime(deadline),
                                 [this] { return unclaimed_.empty(); });
}

int UnaryCallSet::FinishUnclaimed(const grpc::Status& status) {
  std::vector<std::shared_ptr<UnaryCall>> calls;
  {
    std::lock_guard<std::mutex> lock(mu_);
    // An unclaimed call is not finished, so gRPC still holds it and self_ is set.
    for (UnaryCall* call : unclaimed_) calls.push_back(call->self_);
  }
  int finished = 0;
  for (const std::shared_ptr<UnaryCall>& call : calls) {
    if (call->Claim()) {
      call->Finish(status, nullptr);
      ++finished;
    }
  }
  return finished;
}

}  // namespace trajpred::server
