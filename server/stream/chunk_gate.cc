#include "server/stream/chunk_gate.h"

#include <algorithm>
#include <utility>

namespace trajpred::server {

ChunkGate::ChunkGate(int slots) : slots_(std::max(1, slots)) {}

void ChunkGate::Enter(Submit submit) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    waiting_.push_back(std::move(submit));
  }
  Pump();
}

void ChunkGate::Release() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    --running_;
  }
  Pump();
}

void ChunkGate::Pump() {
  // A chunk refused by the queue is done inside its submit, which releases its slot and pumps
  // again: that nested call leaves the work to the loop already running on this thread instead
  // of recursing once per chunk.
  thread_local const ChunkGate* pumping = nullptr;
  if (pumping == this) return;
  const ChunkGate* const outer = pumping;
  pumping = this;
  for (;;) {
    Submit submit;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (waiting_.empty() || running_ >= slots_) break;
      submit = std::move(waiting_.front());
      waiting_.pop_front();
      ++running_;
    }
    submit();
  }
  pumping = outer;
}

}  // namespace trajpred::server
