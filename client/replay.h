// trajpred-client replay: streams an NGSIM file to SceneStream as a traffic-management centre
// would (every vehicle of every frame, metres, 10 Hz) and reports RMSE at 1–5 s against the
// file's own future, vehicles predicted per frame and per-frame latency percentiles.
#ifndef TRAJPRED_CLIENT_REPLAY_H_
#define TRAJPRED_CLIENT_REPLAY_H_

namespace trajpred::client {

// argv[1] is "replay"; returns the process exit code.
int RunReplay(int argc, char** argv);

}  // namespace trajpred::client

#endif  // TRAJPRED_CLIENT_REPLAY_H_
