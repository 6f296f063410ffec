// Recording and submission: a primary command buffer with its own fence.
// Record dispatches (with barriers between dependent ones), then
// submit_and_wait(); the same buffer can be re-recorded after that. Move-only.
#pragma once

#include <vulkan/vulkan.h>

#include <cstddef>
#include <vector>

#include "linktrack/vk/buffer.h"
#include "linktrack/vk/context.h"
#include "linktrack/vk/pipeline.h"

namespace linktrack::vk {

class CommandBuffer {
 public:
  CommandBuffer() = default;
  explicit CommandBuffer(const Context& context);
  ~CommandBuffer();
  CommandBuffer(CommandBuffer&& other) noexcept;
  CommandBuffer& operator=(CommandBuffer&& other) noexcept;
  CommandBuffer(const CommandBuffer&) = delete;
  CommandBuffer& operator=(const CommandBuffer&) = delete;

  void begin();
  // Binds the pipeline and its descriptor set, pushes `push` and dispatches.
  void dispatch(const ComputePipeline& pipeline, uint32_t groups_x, uint32_t groups_y = 1,
                uint32_t groups_z = 1, const void* push = nullptr, size_t push_bytes = 0);
  // Makes every shader write before it visible to every shader read after it.
  void barrier();
  void fill(Buffer& buffer, uint32_t value);
  // Ends recording, submits, waits for completion.
  void submit_and_wait();

  VkCommandBuffer handle() const { return cmd_; }

 private:
  void release() noexcept;

  const Context* context_ = nullptr;
  VkCommandBuffer cmd_ = VK_NULL_HANDLE;
  VkFence fence_ = VK_NULL_HANDLE;
  bool recording_ = false;
};

}  // namespace linktrack::vk
