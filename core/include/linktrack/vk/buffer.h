// A buffer (usable as storage, uniform or texel buffer) in host-visible memory (device-local too where the device
// offers such a type), mapped for its whole life. Move-only; frees itself.
// Transfers read CopyFromCpu / CopyToCpu style: copy_from_cpu, copy_to_cpu.
#pragma once

#include <vulkan/vulkan.h>

#include <cstddef>
#include <vector>

#include "linktrack/vk/context.h"

namespace linktrack::vk {

class Buffer {
 public:
  Buffer() = default;
  // `bytes` may be 0: a 16-byte buffer is made so that it can still be bound.
  Buffer(const Context& context, size_t bytes);
  ~Buffer();
  Buffer(Buffer&& other) noexcept;
  Buffer& operator=(Buffer&& other) noexcept;
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;

  void copy_from_cpu(const void* data, size_t bytes, size_t offset = 0);
  void copy_to_cpu(void* data, size_t bytes, size_t offset = 0) const;
  template <class T>
  void copy_from_cpu(const std::vector<T>& v) { copy_from_cpu(v.data(), v.size() * sizeof(T)); }
  template <class T>
  void copy_to_cpu(std::vector<T>& v) const { copy_to_cpu(v.data(), v.size() * sizeof(T)); }
  // Fills the first `bytes` (all when 0) with zeros from the host.
  void zero(size_t bytes = 0);

  // Grows (reallocates, contents lost) when smaller than `bytes`.
  void reserve(const Context& context, size_t bytes);

  VkBuffer handle() const { return buffer_; }
  size_t size() const { return size_; }
  bool valid() const { return buffer_ != VK_NULL_HANDLE; }

 private:
  void release() noexcept;

  VkDevice device_ = VK_NULL_HANDLE;
  VkBuffer buffer_ = VK_NULL_HANDLE;
  VkDeviceMemory memory_ = VK_NULL_HANDLE;
  void* mapped_ = nullptr;
  size_t size_ = 0;
  bool coherent_ = true;
  VkDeviceSize atom_ = 1;
};

}  // namespace linktrack::vk
