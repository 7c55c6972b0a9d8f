// The unary calls of a service as reactors of gRPC's raw (ByteBuffer) callback API, and the set
// of those in flight.
//
// The service parses each request itself, into the call's protobuf arena: gRPC's typed handlers
// answer a body that does not parse with UNIMPLEMENTED and an empty message before any handler
// runs (so it is not counted either). A call is finished exactly once, by whoever claims it
// first — its handler, the worker that computed it, or the drain — so a worker finishing late
// never touches a call the drain already answered.
//
// A call is in flight from its arrival until it is answered; from then until gRPC has sent the
// answer it is undelivered, counted against its connection (a client that does not read its
// answers, its HTTP/2 window closed, holds them there) and cancelled once it has waited the send
// timeout, so that unread answers neither hold the in-flight budget nor memory for ever.
//
//   std::shared_ptr<UnaryCall> call = calls.Begin(Method::kPredict, ctx, response);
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
#include <list>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "absl/container/flat_hash_map.h"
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
  UnaryCall(UnaryCallSet* set, Method method, grpc::CallbackServerContext* ctx,
            grpc::ByteBuffer* response);

  Method method() const { return method_; }
  absl::Time start() const { return start_; }
  // The connection the call came on (gRPC's peer: "ipv4:ADDRESS:PORT" names one TCP connection).
  const std::string& peer() const { return peer_; }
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
  // Cancels the call unless gRPC is done with it.
  void CancelUnsent();

  UnaryCallSet* const set_;
  const Method method_;
  const absl::Time start_;
  const std::string peer_;
  grpc::ByteBuffer* const response_;
  // gRPC's context, valid until OnDone returns; OnDone clears it under the lock, so that a
  // cancel from another thread never meets a context gRPC has freed.
  std::mutex ctx_mu_;
  grpc::CallbackServerContext* ctx_;  // guarded by ctx_mu_
  // Where the call waits in UnaryCallSet::unsent_ (guarded by the set's mu_).
  absl::Time send_deadline_;
  std::list<UnaryCall*>::iterator unsent_at_;
  bool waiting_to_send_ = false;
  google::protobuf::Arena arena_;
  std::atomic<bool> claimed_{false};
  std::atomic<bool> cancelled_{false};
  // gRPC's reference to the call, dropped in OnDone; work in flight holds its own.
  std::shared_ptr<UnaryCall> self_;
};

class UnaryCallSet {
 public:
  struct Options {
    // Undelivered answers on one connection at which its new calls are refused
    // RESOURCE_EXHAUSTED.
    int max_undelivered_per_connection = 64;
    // How long an answer may wait to be sent before its call is cancelled.
    absl::Duration send_timeout = absl::Seconds(30);
  };
  // `finished` runs on every Finish (the service counts the call by method and code there).
  using FinishedHook = std::function<void(Method, absl::Time start, const grpc::Status&)>;
  UnaryCallSet(Metrics* metrics, Options options, FinishedHook finished);
  ~UnaryCallSet();  // every call must be done (after grpc::Server::Shutdown returned)

  // A new call, counted as started and in flight until it is answered.
  std::shared_ptr<UnaryCall> Begin(Method method, grpc::CallbackServerContext* ctx,
                                   grpc::ByteBuffer* response);

  // Calls begun and not yet answered, this one included.
  int64_t in_flight() const { return in_flight_.load(); }
  int64_t started() const { return started_.load(); }
  int64_t finished() const { return finished_.load(); }

  // OK, or RESOURCE_EXHAUSTED when `call`'s connection has max_undelivered_per_connection
  // answers that gRPC could not send yet (its client is not reading them).
  grpc::Status CheckConnection(const UnaryCall& call);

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
  // `call` is answered: out of flight, undelivered until Done.
  void Finished(UnaryCall& call, const grpc::Status& status);
  void Done(UnaryCall& call);
  // Cancels the calls whose answers have waited send_timeout, until the destructor.
  void CancelLateSends();

  Metrics* const metrics_;
  const Options options_;
  const FinishedHook finished_hook_;
  std::atomic<int64_t> in_flight_{0};
  std::atomic<int64_t> started_{0};
  std::atomic<int64_t> finished_{0};
  std::atomic<bool> draining_{false};
  std::mutex mu_;
  std::condition_variable all_claimed_;
  absl::flat_hash_set<UnaryCall*> unclaimed_;  // guarded by mu_
  // Answered calls not yet done, oldest first (all wait the same send_timeout), and their
  // number per connection; guarded by mu_.
  std::list<UnaryCall*> unsent_;
  absl::flat_hash_map<std::string, int> unsent_by_peer_;
  std::condition_variable unsent_changed_;
  bool stopping_ = false;  // guarded by mu_
  std::thread send_timer_;
};

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_UNARY_CALL_H_
