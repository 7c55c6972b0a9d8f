// The unary calls of a service as reactors of gRPC's raw (ByteBuffer) callback API, and the set
// of those in flight.
//
// The service parses each request itself, into the call's protobuf arena: gRPC's typed handlers
// answer a body that does not parse with UNIMPLEMENTED and an empty message before any handler
// runs (so it is not counted either). A call is finished exactly once, by whoever claims it
// first — its handler, the worker that computed it, or the drain — so a worker finishing late
// never touches a call the drain already answered.
//
//   std::shared_ptr<UnaryCall> call = calls.Begin(Method::kPredict, response);
//   auto* request = call->Parse<v1::PredictRequest>(*raw, &status);
//   ...
//   if (call->Claim()) call->Finish(status, &reply);  // reply: a message on call->arena()
//
// Thread-safe.
#ifndef TRAJPRED_SERVER_UNARY_CALL_H_
#define TRAJPRED_SERVER_UNARY_CALL_H_

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>

#include "absl/container/flat_hash_set.h"
#include "absl/time/time.h"
#include "google/protobuf/arena.h"
#include "google/protobuf/message_lite.h"
#include "grpcpp/grpcpp.h"
#include "server/metrics.h"

namespace trajpred::server {

class UnaryCallSet;

class UnaryCall final : public grpc::ServerUnaryReactor {
 public:
  UnaryCall(UnaryCallSet* set, Method method, grpc::ByteBuffer* response);

  Method method() const { return method_; }
  absl::Time start() const { return start_; }
  google::protobuf::Arena* arena() { return &arena_; }

  // A new M on the arena parsed from `request`; nullptr and *status INVALID_ARGUMENT ("the
  // request body is not a valid trajpred.v1.PredictRequest: …", saying which string field is
  // not UTF-8 when that is why) when it does not parse. Protobuf logs nothing meanwhile.
  template <typename M>
  M* Parse(const grpc::ByteBuffer& request, grpc::Status* status) {
    M* message = google::protobuf::Arena::CreateMessage<M>(&arena_);
    *status = ParseInto(request, message);
    return status->ok() ? message : nullptr;
  }

  // True once the client cancelled or the call was claimed: queued work for it can be dropped.
  bool cancelled() const { return cancelled_.load() || claimed_.load(); }

  // True for the first caller only, who must then Finish; the others must leave the call and
  // its messages alone.
  bool Claim();

  // After a successful Claim: counts the call and sends `status`, with `response` serialized as
  // the reply when the status is OK (`response` may be null otherwise).
  void Finish(const grpc::Status& status, const google::protobuf::MessageLite* response);

  void OnCancel() override;
  void OnDone() override;

 private:
  friend class UnaryCallSet;
  grpc::Status ParseInto(const grpc::ByteBuffer& request, google::protobuf::MessageLite* message);

  UnaryCallSet* const set_;
  const Method method_;
  const absl::Time start_;
  grpc::ByteBuffer* const response_;
  google::protobuf::Arena arena_;
  std::atomic<bool> claimed_{false};
  std::atomic<bool> cancelled_{false};
  // gRPC's reference to the call, dropped in OnDone; work in flight holds its own.
  std::shared_ptr<UnaryCall> self_;
};

class UnaryCallSet {
 public:
  // `finished` runs on every Finish (the service counts the call by method and code there).
  using FinishedHook = std::function<void(Method, absl::Time start, const grpc::Status&)>;
  UnaryCallSet(Metrics* metrics, FinishedHook finished);
  ~UnaryCallSet();  // every call must be done (after grpc::Server::Shutdown returned)

  // A new call, counted as started and in flight until gRPC is done with it.
  std::shared_ptr<UnaryCall> Begin(Method method, grpc::ByteBuffer* response);

  // Calls begun and not yet done with (finished and sent), this one included.
  int64_t in_flight() const { return in_flight_.load(); }
  int64_t started() const { return started_.load(); }
  int64_t finished() const { return finished_.load(); }

  // From now on draining() is true: the service answers new calls UNAVAILABLE.
  void StartDrain() { draining_.store(true); }
  bool draining() const { return draining_.load(); }

  // Waits until no call is left unclaimed, or until `deadline`; true when none is.
  bool AwaitUnclaimed(absl::Time deadline);
  // Claims every call not claimed yet and finishes it with `status`; returns how many.
  int FinishUnclaimed(const grpc::Status& status);

 private:
  friend class UnaryCall;
  void Claimed(UnaryCall* call);
  void Finished(const UnaryCall& call, const grpc::Status& status);
  void Done();

  Metrics* const metrics_;
  const FinishedHook finished_hook_;
  std::atomic<int64_t> in_flight_{0};
  std::atomic<int64_t> started_{0};
  std::atomic<int64_t> finished_{0};
  std::atomic<bool> draining_{false};
  std::mutex mu_;
  std::condition_variable all_claimed_;
  absl::flat_hash_set<UnaryCall*> unclaimed_;  // guarded by mu_
};

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_UNARY_CALL_H_
