// trajpred-client replay: streams an NGSIM file to SceneStream as a traffic-management centre
// would (every vehicle of every frame, metres, 10 Hz) and reports RMSE at 1–5 s against the
// file's own future, vehicles predicted per frame and per-frame latency percentiles, optionally
// with a progress line and every prediction saved to a file (client/replay_predictions.h).
// trajpred-client score: the same RMSE from such a file, offline. Both are thin commands on the
// replay library (client/replay_*.h): they read the flags into its options, call it, and print.
#ifndef TRAJPRED_CLIENT_REPLAY_H_
#define TRAJPRED_CLIENT_REPLAY_H_

#include "util/flags.h"

namespace trajpred::client {

// The `replay` command: its usage, its flags (the connection's but --timeout: the stream lasts as
// long as the file) and what it does.
Command ReplayCommand();

// The `score` command: --predictions FILE (replay --out) against --ngsim FILE's recorded future.
Command ScoreCommand();

}  // namespace trajpred::client

#endif  // TRAJPRED_CLIENT_REPLAY_H_
