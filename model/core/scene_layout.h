// The fixed tensor shapes of docs/MODEL.md: what a scene and a future are, in memory.
//
// A scene is 9 slots × 16 history points × (x, y), float, slot-major then time, ego-centred
// (the ego's position at the current time is the origin), in feet. A future is the ego's
// 10 points × (x, y) at t+0.5 s … t+5.0 s in the same frame. Batches are scenes back to back.
// A scene's slot mask says which of its nine slots hold a vehicle; an empty slot's history
// values are never read (docs/MODEL.md, "Empty slots").
#ifndef TRAJPRED_MODEL_CORE_SCENE_LAYOUT_H_
#define TRAJPRED_MODEL_CORE_SCENE_LAYOUT_H_

#include <cstddef>
#include <cstdint>

namespace trajpred {

inline constexpr int kSlots = 9;
inline constexpr int kEgoSlot = 4;  // 0-based: slot 5 of docs/MODEL.md.
inline constexpr int kHistoryPoints = 16;
inline constexpr int kFuturePoints = 10;
inline constexpr int kCoords = 2;  // x lateral, y longitudinal.
inline constexpr double kHistoryStepSeconds = 0.2;
inline constexpr double kFutureStepSeconds = 0.5;
inline constexpr double kMetresPerFoot = 0.3048;

inline constexpr std::size_t kSceneFloats = kSlots * kHistoryPoints * kCoords;  // 288
inline constexpr std::size_t kFutureFloats = kFuturePoints * kCoords;           // 20

// The name of a 0-based slot (docs/MODEL.md): "left-lane following" … "right-lane preceding".
inline const char* SlotName(int slot) {
  static constexpr const char* kNames[kSlots] = {"left-lane following",
                                                 "left-lane nearest",
                                                 "left-lane preceding",
                                                 "own-lane following",
                                                 "ego",
                                                 "own-lane preceding",
                                                 "right-lane following",
                                                 "right-lane nearest",
                                                 "right-lane preceding"};
  return kNames[slot];
}

// Which slots of a scene hold a vehicle: bit s set = 0-based slot s present. The ego's bit is
// always set (Predictor::Predict refuses a mask without it, see CheckSlotMasks); bits above
// slot 9 are never set.
using SlotMask = uint16_t;
inline constexpr SlotMask kAllSlots = (1u << kSlots) - 1;  // 0x1FF: a complete scene

constexpr SlotMask SlotBit(int slot) { return static_cast<SlotMask>(1u << slot); }
constexpr bool SlotPresent(SlotMask mask, int slot) { return (mask & SlotBit(slot)) != 0; }

// Index of (slot, point, coord) inside one scene.
constexpr std::size_t SceneIndex(int slot, int point, int coord) {
  return (static_cast<std::size_t>(slot) * kHistoryPoints + point) * kCoords + coord;
}
// Index of (point, coord) inside one future.
constexpr std::size_t FutureIndex(int point, int coord) {
  return static_cast<std::size_t>(point) * kCoords + coord;
}

}  // namespace trajpred

#endif  // TRAJPRED_MODEL_CORE_SCENE_LAYOUT_H_
