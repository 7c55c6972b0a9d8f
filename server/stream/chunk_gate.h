// The gate every streamed frame's inference jobs pass: at most `slots` chunks (one per inference
// worker) run at a time over all streams, the rest wait in arrival order. So a large frame uses
// every core, and a unary call queued meanwhile waits behind one chunk per worker at most, not
// behind whole frames. Thread-safe.
#ifndef TRAJPRED_SERVER_STREAM_CHUNK_GATE_H_
#define TRAJPRED_SERVER_STREAM_CHUNK_GATE_H_

#include <deque>
#include <functional>
#include <mutex>

namespace trajpred::server {

class ChunkGate {
 public:
  // Hands one chunk on (to the inference queue).
  using Submit = std::function<void()>;

  explicit ChunkGate(int slots);  // at least one slot
  ChunkGate(const ChunkGate&) = delete;
  ChunkGate& operator=(const ChunkGate&) = delete;

  // Runs `submit` once a slot is free (at once if one is, on this thread), holding the slot
  // until Release. `submit` may call Release itself (a refused job), without the calls nesting
  // once per waiting chunk.
  void Enter(Submit submit);

  // Frees the slot of a chunk that is done, running the next waiting one on this thread.
  void Release();

 private:
  void Pump();

  const int slots_;
  std::mutex mu_;               // never held while calling out
  std::deque<Submit> waiting_;  // guarded by mu_
  int running_ = 0;             // guarded by mu_
};

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_STREAM_CHUNK_GATE_H_
