// A compute pipeline made from embedded SPIR-V, with its binding layout:
// `num_buffers` storage buffers at bindings 0..n-1 of set 0, and an optional
// push-constant block. Buffers are bound by binding index before recording.
// Move-only.
#pragma once

#include <vulkan/vulkan.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "linktrack/vk/buffer.h"
#include "linktrack/vk/context.h"

namespace linktrack::vk {

struct SpecConstant {
  uint32_t id;
  uint32_t value;  // 32-bit int/uint/float bits
};

class ComputePipeline {
 public:
  ComputePipeline() = default;
  ComputePipeline(const Context& context, const uint32_t* spirv, size_t spirv_bytes,
                  uint32_t num_buffers, uint32_t push_constant_bytes, std::string name,
                  const std::vector<SpecConstant>& spec = {});
  ~ComputePipeline();
  ComputePipeline(ComputePipeline&& other) noexcept;
  ComputePipeline& operator=(ComputePipeline&& other) noexcept;
  ComputePipeline(const ComputePipeline&) = delete;
  ComputePipeline& operator=(const ComputePipeline&) = delete;

  // Points `binding` at the whole of `buffer`.
  void bind(uint32_t binding, const Buffer& buffer);

  VkPipeline handle() const { return pipeline_; }
  VkPipelineLayout layout() const { return layout_; }
  VkDescriptorSet descriptor_set() const { return set_; }
  uint32_t push_constant_bytes() const { return push_bytes_; }
  uint32_t num_buffers() const { return num_buffers_; }
  const std::string& name() const { return name_; }

 private:
  void release() noexcept;

  VkDevice device_ = VK_NULL_HANDLE;
  VkShaderModule module_ = VK_NULL_HANDLE;
  VkDescriptorSetLayout set_layout_ = VK_NULL_HANDLE;
  VkPipelineLayout layout_ = VK_NULL_HANDLE;
  VkPipeline pipeline_ = VK_NULL_HANDLE;
  VkDescriptorPool pool_ = VK_NULL_HANDLE;
  VkDescriptorSet set_ = VK_NULL_HANDLE;
  uint32_t push_bytes_ = 0, num_buffers_ = 0;
  std::string name_;
};

}  // namespace linktrack::vk
