// The single-scene path reuses its scratch space: after a warm-up call, predicting another scene
// allocates nothing. Every malloc of this binary (Eigen's temporaries included: the model library
// is linked statically with --wrap=malloc) and every operator new is counted. (Batches are not
// held to this: for products larger than its stack limit Eigen allocates its packing buffers,
// once per chunk of scenes, which costs nothing measurable next to the chunk's compute.)
#include <cstdlib>
#include <new>
#include <vector>

#include "gtest/gtest.h"
#include "model/core/model_params.h"
#include "model/core/predictor.h"
#include "tests/model/test_util.h"

namespace {
thread_local long allocations = 0;
}  // namespace

extern "C" void* __real_malloc(size_t size);
extern "C" void* __wrap_malloc(size_t size) {
  ++allocations;
  return __real_malloc(size);
}

void* operator new(size_t size) {
  ++allocations;
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }

namespace trajpred {
namespace {

class AllocationTest : public ::testing::TestWithParam<Architecture> {};

TEST_P(AllocationTest, SingleScenePathAllocatesNothingAfterWarmUp) {
  std::unique_ptr<Predictor> predictor = MakePredictor(InitParams(GetParam(), 1));
  const std::vector<float> scenes = testing::RandomScenes(2, 3);
  std::vector<float> future(kFutureFloats);
  ASSERT_TRUE(
      predictor->Predict(absl::MakeConstSpan(scenes.data(), kSceneFloats), absl::MakeSpan(future))
          .ok());
  const long before = allocations;
  for (int repeat = 0; repeat < 10; ++repeat) {
    absl::Status status = predictor->Predict(
        absl::MakeConstSpan(scenes.data() + kSceneFloats, kSceneFloats), absl::MakeSpan(future));
    EXPECT_TRUE(status.ok());
  }
  EXPECT_EQ(allocations - before, 0);
}

TEST_P(AllocationTest, SingleSceneWithEmptySlotsAllocatesNothingAfterWarmUp) {
  std::unique_ptr<Predictor> predictor = MakePredictor(InitParams(GetParam(), 1));
  const std::vector<float> scenes = testing::RandomScenes(2, 3);
  const std::vector<SlotMask> masks = testing::RandomMasks(9, 4);
  std::vector<float> future(kFutureFloats);
  ASSERT_TRUE(predictor
                  ->Predict(absl::MakeConstSpan(scenes.data(), kSceneFloats),
                            absl::MakeConstSpan(&masks[8], 1), absl::MakeSpan(future))
                  .ok());
  const long before = allocations;
  for (int repeat = 0; repeat < 10; ++repeat) {
    absl::Status status =
        predictor->Predict(absl::MakeConstSpan(scenes.data() + kSceneFloats, kSceneFloats),
                           absl::MakeConstSpan(&masks[repeat % 9], 1), absl::MakeSpan(future));
    EXPECT_TRUE(status.ok());
  }
  EXPECT_EQ(allocations - before, 0);
}

INSTANTIATE_TEST_SUITE_P(AllArchitectures, AllocationTest, ::testing::ValuesIn(AllArchitectures()),
                         [](const auto& info) {
                           return std::string(ArchitectureName(info.param));
                         });

}  // namespace
}  // namespace trajpred
