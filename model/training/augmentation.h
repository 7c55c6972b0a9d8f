// Ways of showing the trainer more varied pieces than the dataset holds, applied to one piece
// (a scene and its future, ego-centred feet, model/core/scene_layout.h) in place.
#ifndef TRAJPRED_MODEL_TRAINING_AUGMENTATION_H_
#define TRAJPRED_MODEL_TRAINING_AUGMENTATION_H_

#include <random>

#include "model/core/scene_layout.h"

namespace trajpred {

// The piece seen in a mirror along the road's axis: every lateral x negated and the left and
// right lanes exchanged (slots 1–3 ↔ 7–9 of docs/MODEL.md, each keeping its column), so a
// lane change to the left becomes one to the right with the same neighbours beside it.
void MirrorPiece(float* scene, float* future);

// The slot mask of the mirrored piece: the bits of slots 1–3 and 7–9 exchanged.
SlotMask MirrorSlotMask(SlotMask mask);

// Adds independent N(0, sigma²) feet to both coordinates of every history point of the eight
// neighbours; the ego's history and the future are left as they are. The normal deviates are
// made from `rng`'s raw 64-bit stream by Box–Muller (std::normal_distribution's algorithm is
// left to the library), so a seed gives the same noise wherever libm rounds alike.
void AddNeighbourNoise(float* scene, double sigma, std::mt19937_64& rng);

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_TRAINING_AUGMENTATION_H_
