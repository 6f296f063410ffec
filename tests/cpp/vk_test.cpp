// The Vulkan layer on the default device (lavapipe without a GPU).
#include <random>

#include "linktrack/error.h"
#include "linktrack/vk/buffer.h"
#include "linktrack/vk/context.h"
#include "linktrack/vk/selftest.h"
#include "test_util.h"

namespace linktrack {
namespace {

TEST(Vulkan, ListsDevices) {
  auto devices = vk::list_devices();
  ASSERT_FALSE(devices.empty());
  bool cpu = false;
  for (const auto& d : devices) cpu |= d.type == "cpu";
  EXPECT_TRUE(cpu) << "lavapipe (llvmpipe) should be among the devices";
}

TEST(Vulkan, AddArraysMatchesCpu) {
  vk::Context ctx;
  std::mt19937 rng(test::test_seed());
  std::uniform_real_distribution<float> u(-100, 100);
  const size_t n = 100003;  // not a multiple of the workgroup size
  std::vector<float> a(n), b(n);
  for (size_t i = 0; i < n; ++i) a[i] = u(rng), b[i] = u(rng);
  std::vector<float> c = vk::add_arrays(ctx, a, b);
  ASSERT_EQ(c.size(), n);
  for (size_t i = 0; i < n; ++i) ASSERT_EQ(c[i], a[i] + b[i]) << "element " << i;
}

TEST(Vulkan, ForcedDeviceByName) {
  vk::ContextOptions o;
  o.device_name = "llvmpipe";
  vk::Context ctx(o);
  EXPECT_NE(ctx.info().name.find("llvmpipe"), std::string::npos);
  o.device_name = "no-such-gpu";
  EXPECT_THROW_MSG(vk::Context{o}, DeviceError, "matches 'no-such-gpu'");
}

TEST(Vulkan, BufferIsMoveOnlyAndChecksBounds) {
  vk::Context ctx;
  vk::Buffer a(ctx, 64);
  vk::Buffer b = std::move(a);
  EXPECT_FALSE(a.valid());
  EXPECT_TRUE(b.valid());
  float x[32] = {};
  EXPECT_THROW(b.copy_from_cpu(x, sizeof x), DeviceError);
  static_assert(!std::is_copy_constructible_v<vk::Buffer>);
}

}  // namespace
}  // namespace linktrack
