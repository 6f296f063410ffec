// The Vulkan context: one instance, one physical device, one logical device
// with one compute queue and a command pool. Device choice: a discrete GPU,
// else an integrated or virtual GPU, else a CPU device (Mesa's lavapipe).
// A device can be forced by (part of) its name, through ContextOptions or the
// environment variable LINKTRACK_VK_DEVICE (the option wins).
//
// Everything made from a context (buffers, pipelines, command buffers) keeps a
// pointer to it: the context must outlive them. Move-only.
#pragma once

#include <vulkan/vulkan.h>

#include <cstdint>
#include <string>
#include <vector>

namespace linktrack::vk {

struct DeviceInfo {
  std::string name;
  std::string type;  // "discrete", "integrated", "virtual", "cpu", "other"
  std::string driver;
  uint32_t vendor_id = 0, device_id = 0;
  std::string api_version;  // "1.3.230"
  uint32_t subgroup_size = 0;
};

// The devices the Vulkan loader offers. DeviceError when there is no driver.
std::vector<DeviceInfo> list_devices();

struct ContextOptions {
  std::string device_name;  // case-insensitive substring; empty: automatic
  bool validation = false;  // enable VK_LAYER_KHRONOS_validation when installed
};

class Context {
 public:
  explicit Context(const ContextOptions& options = {});
  ~Context();
  Context(Context&& other) noexcept;
  Context& operator=(Context&& other) noexcept;
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  VkDevice device() const { return device_; }
  VkPhysicalDevice physical_device() const { return physical_; }
  VkQueue queue() const { return queue_; }
  uint32_t queue_family() const { return queue_family_; }
  VkCommandPool command_pool() const { return pool_; }
  const DeviceInfo& info() const { return info_; }
  const VkPhysicalDeviceLimits& limits() const { return limits_; }

  // A memory type index with all of `required` (and as many of `preferred`
  // as possible) among those allowed by `type_bits`; DeviceError if none.
  uint32_t memory_type(uint32_t type_bits, VkMemoryPropertyFlags required,
                       VkMemoryPropertyFlags preferred) const;

 private:
  void release() noexcept;

  VkInstance instance_ = VK_NULL_HANDLE;
  VkPhysicalDevice physical_ = VK_NULL_HANDLE;
  VkDevice device_ = VK_NULL_HANDLE;
  VkQueue queue_ = VK_NULL_HANDLE;
  uint32_t queue_family_ = 0;
  VkCommandPool pool_ = VK_NULL_HANDLE;
  DeviceInfo info_;
  VkPhysicalDeviceLimits limits_{};
  VkPhysicalDeviceMemoryProperties memory_{};
};

// Throws DeviceError naming `what` when `result` is not VK_SUCCESS.
void check(VkResult result, const char* what);

}  // namespace linktrack::vk
