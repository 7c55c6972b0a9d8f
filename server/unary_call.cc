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

UnaryCall::UnaryCall(UnaryCallSet* set, Method method, grpc::ByteBuffer* response)
    : set_(set), method_(method), start_(absl::Now()), response_(response) {}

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

void UnaryCall::OnDone() {
  // The last reference may be this one: nothing of the call is touched after the reset.
  std::shared_ptr<UnaryCall> self = std::move(self_);
  UnaryCallSet* set = set_;
  self.reset();
  set->Done();
}

UnaryCallSet::UnaryCallSet(Metrics* metrics, FinishedHook finished)
    : metrics_(metrics), finished_hook_(std::move(finished)) {}

UnaryCallSet::~UnaryCallSet() = default;

std::shared_ptr<UnaryCall> UnaryCallSet::Begin(Method method, grpc::ByteBuffer* response) {
  auto call = std::make_shared<UnaryCall>(this, method, response);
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

void UnaryCallSet::Finished(const UnaryCall& call, const grpc::Status& status) {
  finished_hook_(call.method(), call.start(), status);
  finished_.fetch_add(1);
}

void UnaryCallSet::Done() {
  in_flight_.fetch_sub(1);
  metrics_->AddCallsInFlight(-1);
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
