#include "model/training/test_vehicle_masking.h"

#include <algorithm>
#include <set>
#include <tuple>

#include "model/core/scene_layout.h"

namespace trajpred {

MaskedTestVehicles EmptyTestVehicleSlots(Dataset& data, std::vector<SlotMask>& masks,
                                         const std::vector<size_t>& train,
                                         const std::vector<size_t>& test) {
  using VehicleKey = std::tuple<uint32_t, int32_t, int32_t>;  // source, period, vehicle id
  std::set<VehicleKey> test_egos;
  for (size_t i : test) {
    const PieceInfo& p = data.pieces[i];
    test_egos.insert({p.source, p.period, p.vehicle_id});
  }
  MaskedTestVehicles out;
  for (size_t i : train) {
    const PieceInfo& p = data.pieces[i];
    if (test_egos.contains({p.source, p.period, p.vehicle_id})) continue;
    bool touched = false;
    for (int s = 0; s < kSlots; ++s) {
      const int32_t id = p.neighbour_ids[s];
      if (s == kEgoSlot || id == kNoNeighbourId || !test_egos.contains({p.source, p.period, id}))
        continue;
      if (masks.empty()) masks.assign(data.size(), kAllSlots);
      if (SlotPresent(masks[i], s)) {
        masks[i] = static_cast<SlotMask>(masks[i] & ~SlotBit(s));
        float* scene = data.scenes.data() + i * kSceneFloats + SceneIndex(s, 0, 0);
        std::fill(scene, scene + kHistoryPoints * kCoords, 0.0f);
        data.pieces[i].slots = masks[i];
        ++out.slots_emptied;
        touched = true;
      }
    }
    out.pieces_touched += touched;
  }
  return out;
}

}  // namespace trajpred
