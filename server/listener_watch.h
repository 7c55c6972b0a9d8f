// Notice of gRPC's listener giving up. gRPC 1.51 stops accepting connections for good after an
// accept() fails for want of file descriptors: it logs "Failed accept4: Too many open files" once,
// connections already open go on, and the kernel still completes TCP handshakes on the port, so
// a TCP probe sees nothing wrong while no new client is ever served. gRPC offers no way to
// re-arm the listener, so the only cure is a new one: trajpred-server drains and exits 3 for its
// supervisor to restart it.
//
// Watching means routing gRPC's log through a function that writes it as gRPC would and looks
// for that line; installed by the first AddListenerFailureHook. Thread-safe.
#ifndef TRAJPRED_SERVER_LISTENER_WATCH_H_
#define TRAJPRED_SERVER_LISTENER_WATCH_H_

#include <functional>

namespace trajpred::server {

// `hook` runs on the gRPC thread that logged the failure, with gRPC's locks held: it must return
// at once (set a flag, send a signal). Returns an id for RemoveListenerFailureHook.
int AddListenerFailureHook(std::function<void()> hook);
void RemoveListenerFailureHook(int id);

}  // namespace trajpred::server

#endif  // TRAJPRED_SERVER_LISTENER_WATCH_H_
