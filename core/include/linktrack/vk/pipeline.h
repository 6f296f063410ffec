// A compute pipeline made from embedded SPIR-V, with its binding layout (set
// 0, bindings 0..n-1, each a storage buffer, a uniform buffer or a
// uniform/storage texel buffer) and an optional
// push-constant block. Resources are bound by binding index before
// recording. Move-only.
#pragma once

#include <vulkan/vulkan.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "linktrack/vk/buffer.h"
#include "linktrack/vk/buffer_view.h"
#include "linktrack/vk/context.h"

namespace linktrack::vk {

enum class Binding { StorageBuffer, UniformBuffer, UniformTexelBuffer, StorageTexelBuffer };

struct SpecConstant {
  uint32_t id;
  uint32_t value;  // 32-bit int/uint/float bits
};

class ComputePipeline {
 public:
  ComputePipeline() = default;
  // All bindings storage buffers.
  ComputePipeline(const Context& context, const uint32_t* spirv, size_t spirv_bytes,
                  uint32_t num_buffers, uint32_t push_constant_bytes, std::string name,
                  const std::vector<SpecConstant>& spec = {});
  ComputePipeline(const Context& context, const uint32_t* spirv, size_t spirv_bytes,
                  std::vector<Binding> bindings, uint32_t push_constant_bytes, std::string name,
                  const std::vector<SpecConstant>& spec = {});
  ~ComputePipeline();
  ComputePipeline(ComputePipeline&& other) noexcept;
  ComputePipeline& operator=(ComputePipeline&& other) noexcept;
  ComputePipeline(const ComputePipeline&) = delete;
  ComputePipeline& operator=(const ComputePipeline&) = delete;

  // Points a buffer binding at the whole of `buffer`.
  void bind(uint32_t binding, const Buffer& buffer);
  // Points a texel-buffer binding at `view`.
  void bind(uint32_t binding, const BufferView& view);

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
  std::vector<Binding> bindings_;
  std::string name_;
};

}  // namespace linktrack::vk
