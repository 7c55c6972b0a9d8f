// Request and response messages of a callback RPC on one protobuf Arena per call: a BatchPredict
// of 256 scenes parses ~37,000 Point messages, and an arena turns those allocations into pointer
// bumps freed at once when the call is done.
#ifndef TRAJPRED_SERVER_ARENA_ALLOCATOR_H_
#define TRAJPRED_SERVER_ARENA_ALLOCATOR_H_

#include "google/protobuf/arena.h"
#include "grpcpp/support/message_allocator.h"

namespace trajpred::server {

template <typename Request, typename Response>
class ArenaAllocator final : public grpc::MessageAllocator<Request, Response> {
 public:
  grpc::MessageHolder<Request, Response>* AllocateMessages() override { return new Holder(); }

 private:
  class Holder final : public grpc::MessageHolder<Request, Response> {
   public:
    Holder() {
      this->set_request(google::protobuf::Arena::CreateMessage<Request>(&arena_));
      this->set_response(google::protobuf::Arena::CreateMessage<Response>(&arena_));
    }
    void Release() override { delete this; }

   private:
    google::protobuf::Arena arena_;
  };
};

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_ARENA_ALLOCATOR_H_
