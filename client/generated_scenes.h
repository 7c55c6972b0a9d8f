// Plausible highway scenes on the wire (metres, a road frame far from the ego): nine vehicles in
// three lanes 3.7 m apart, 10–35 m gaps, 20–32 m/s with small lateral drift. For load tests and
// end-to-end tests; deterministic for a seed.
#ifndef TRAJPRED_CLIENT_GENERATED_SCENES_H_
#define TRAJPRED_CLIENT_GENERATED_SCENES_H_

#include <cstdint>
#include <random>

#include "trajpred/v1/trajpred.pb.h"

namespace trajpred::client {

// The ego is at (origin_x, origin_y) now, plus a little noise.
trajpred::v1::Scene GenerateScene(std::mt19937_64& rng, double origin_x = 7.4,
                                  double origin_y = 350.0);

}  // namespace trajpred::client

#endif  // TRAJPRED_CLIENT_GENERATED_SCENES_H_
