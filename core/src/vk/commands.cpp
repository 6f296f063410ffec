#include "linktrack/vk/commands.h"

#include <cstdint>
#include <utility>

#include "linktrack/error.h"

namespace linktrack::vk {

CommandBuffer::CommandBuffer(const Context& context) : context_(&context) {
  VkCommandBufferAllocateInfo ai{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
  ai.commandPool = context.command_pool();
  ai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  ai.commandBufferCount = 1;
  check(vkAllocateCommandBuffers(context.device(), &ai, &cmd_), "vkAllocateCommandBuffers");
  VkFenceCreateInfo fci{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
  VkResult r = vkCreateFence(context.device(), &fci, nullptr, &fence_);
  if (r != VK_SUCCESS) {
    release();
    check(r, "vkCreateFence");
  }
}

void CommandBuffer::begin() {
  check(vkResetCommandBuffer(cmd_, 0), "vkResetCommandBuffer");
  VkCommandBufferBeginInfo bi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  check(vkBeginCommandBuffer(cmd_, &bi), "vkBeginCommandBuffer");
  recording_ = true;
}

void CommandBuffer::dispatch(const ComputePipeline& pipeline, uint32_t gx, uint32_t gy,
                             uint32_t gz, const void* push, size_t push_bytes) {
  if (!recording_) throw DeviceError("CommandBuffer::dispatch before begin()");
  if (push_bytes != pipeline.push_constant_bytes())
    throw DeviceError("pipeline " + pipeline.name() + " expects " +
                      std::to_string(pipeline.push_constant_bytes()) + " push-constant bytes, got " +
                      std::to_string(push_bytes));
  vkCmdBindPipeline(cmd_, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline.handle());
  VkDescriptorSet set = pipeline.descriptor_set();
  vkCmdBindDescriptorSets(cmd_, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline.layout(), 0, 1, &set, 0, nullptr);
  if (push_bytes)
    vkCmdPushConstants(cmd_, pipeline.layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0,
                       static_cast<uint32_t>(push_bytes), push);
  if (gx && gy && gz) vkCmdDispatch(cmd_, gx, gy, gz);
}

void CommandBuffer::barrier() {
  VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
  mb.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT;
  vkCmdPipelineBarrier(cmd_, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                       VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 1, &mb, 0, nullptr, 0, nullptr);
}

void CommandBuffer::fill(Buffer& buffer, uint32_t value) {
  vkCmdFillBuffer(cmd_, buffer.handle(), 0, VK_WHOLE_SIZE, value);
}

void CommandBuffer::submit_and_wait() {
  if (!recording_) throw DeviceError("CommandBuffer::submit_and_wait before begin()");
  // Make shader writes visible to the host's reads of mapped memory.
  VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
  mb.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
  vkCmdPipelineBarrier(cmd_, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                       VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &mb, 0, nullptr, 0, nullptr);
  check(vkEndCommandBuffer(cmd_), "vkEndCommandBuffer");
  recording_ = false;
  VkSubmitInfo si{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  si.commandBufferCount = 1;
  si.pCommandBuffers = &cmd_;
  check(vkResetFences(context_->device(), 1, &fence_), "vkResetFences");
  check(vkQueueSubmit(context_->queue(), 1, &si, fence_), "vkQueueSubmit");
  check(vkWaitForFences(context_->device(), 1, &fence_, VK_TRUE, UINT64_MAX), "vkWaitForFences");
}

void CommandBuffer::release() noexcept {
  if (!context_) return;
  if (fence_) vkDestroyFence(context_->device(), fence_, nullptr);
  if (cmd_) vkFreeCommandBuffers(context_->device(), context_->command_pool(), 1, &cmd_);
  fence_ = VK_NULL_HANDLE;
  cmd_ = VK_NULL_HANDLE;
}

CommandBuffer::~CommandBuffer() { release(); }

CommandBuffer::CommandBuffer(CommandBuffer&& o) noexcept { *this = std::move(o); }

CommandBuffer& CommandBuffer::operator=(CommandBuffer&& o) noexcept {
  if (this != &o) {
    release();
    context_ = std::exchange(o.context_, nullptr);
    cmd_ = std::exchange(o.cmd_, VK_NULL_HANDLE);
    fence_ = std::exchange(o.fence_, VK_NULL_HANDLE);
    recording_ = std::exchange(o.recording_, false);
  }
  return *this;
}

}  // namespace linktrack::vk
