#include "util/cpu_limit.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include "gtest/gtest.h"

namespace trajpred {
namespace {

// A fake cgroup mount in a temporary directory.
class CgroupCpuQuotaTest : public ::testing::Test {
 protected:
  CgroupCpuQuotaTest()
      : root_(std::filesystem::temp_directory_path() /
              ("cgroup_test_" + std::to_string(getpid()) + "_" +
               ::testing::UnitTest::GetInstance()->current_test_info()->name())) {
    std::filesystem::remove_all(root_);
    std::filesystem::create_directories(root_);
  }
  ~CgroupCpuQuotaTest() override { std::filesystem::remove_all(root_); }

  void Write(const std::string& relative, const std::string& text) {
    const std::filesystem::path path = root_ / relative;
    std::filesystem::create_directories(path.parent_path());
    std::ofstream(path) << text;
  }
  std::optional<double> Quota(const std::string& proc_self_cgroup) {
    return CgroupCpuQuota(root_.string(), proc_self_cgroup);
  }

  const std::filesystem::path root_;
};

TEST_F(CgroupCpuQuotaTest, V2QuotaOfTheProcessCgroup) {
  Write("kubepods/pod1/ctr/cpu.max", "150000 100000\n");
  EXPECT_EQ(Quota("0::/kubepods/pod1/ctr\n"), 1.5);
}

TEST_F(CgroupCpuQuotaTest, V2SmallestQuotaOfTheAncestorsApplies) {
  Write("kubepods/pod1/ctr/cpu.max", "max 100000\n");
  Write("kubepods/pod1/cpu.max", "200000 100000\n");
  Write("kubepods/cpu.max", "800000 100000\n");
  EXPECT_EQ(Quota("0::/kubepods/pod1/ctr\n"), 2.0);
}

TEST_F(CgroupCpuQuotaTest, V2InsideACgroupNamespaceReadsTheMount) {
  // The container sees its own cgroup at the mount's root.
  Write("cpu.max", "50000 100000\n");
  EXPECT_EQ(Quota("0::/\n"), 0.5);
}

TEST_F(CgroupCpuQuotaTest, V2MaxMeansNoQuota) {
  Write("cpu.max", "max 100000\n");
  EXPECT_EQ(Quota("0::/\n"), std::nullopt);
}

TEST_F(CgroupCpuQuotaTest, V1CfsQuota) {
  Write("cpu/docker/abc/cpu.cfs_quota_us", "300000\n");
  Write("cpu/docker/abc/cpu.cfs_period_us", "100000\n");
  EXPECT_EQ(Quota("4:memory:/docker/abc\n2:cpu,cpuacct:/docker/abc\n0::/\n"), 3.0);
}

TEST_F(CgroupCpuQuotaTest, V1HostPathNotUnderTheMountReadsTheMount) {
  Write("cpu/cpu.cfs_quota_us", "100000\n");
  Write("cpu/cpu.cfs_period_us", "100000\n");
  EXPECT_EQ(Quota("2:cpu,cpuacct:/kubepods/burstable/pod9/ctr\n"), 1.0);
}

TEST_F(CgroupCpuQuotaTest, V1MinusOneMeansNoQuota) {
  Write("cpu/cpu.cfs_quota_us", "-1\n");
  Write("cpu/cpu.cfs_period_us", "100000\n");
  EXPECT_EQ(Quota("1:cpu:/\n"), std::nullopt);
}

TEST_F(CgroupCpuQuotaTest, MissingOrMalformedFilesAreNoQuota) {
  EXPECT_EQ(Quota("0::/nowhere\n"), std::nullopt);
  Write("cpu.max", "lots\n");
  EXPECT_EQ(Quota("0::/\n"), std::nullopt);
  Write("cpu.max", "0 100000\n");
  EXPECT_EQ(Quota("0::/\n"), std::nullopt);
  EXPECT_EQ(Quota("garbage without colons\n"), std::nullopt);
  EXPECT_EQ(Quota(""), std::nullopt);
}

TEST(UsableCpus, BetweenOneAndTheCores) {
  const int cpus = UsableCpus();
  EXPECT_GE(cpus, 1);
  EXPECT_LE(cpus, static_cast<int>(std::max(1u, std::thread::hardware_concurrency())));
}

}  // namespace
}  // namespace trajpred
