// A typed view of a Buffer (VkBufferView), for texel-buffer bindings: the
// shader reads it with texelFetch (samplerBuffer) or imageLoad/imageStore
// (imageBuffer), which devices serve through their texture units — on
// lavapipe a vector gather instead of a lane-by-lane loop. Move-only; the
// buffer must outlive the view.
#pragma once

#include <vulkan/vulkan.h>

#include "linktrack/vk/buffer.h"
#include "linktrack/vk/context.h"

namespace linktrack::vk {

class BufferView {
 public:
  BufferView() = default;
  BufferView(const Context& context, const Buffer& buffer, VkFormat format);
  ~BufferView();
  BufferView(BufferView&& other) noexcept;
  BufferView& operator=(BufferView&& other) noexcept;
  BufferView(const BufferView&) = delete;
  BufferView& operator=(const BufferView&) = delete;

  VkBufferView handle() const { return view_; }
  bool valid() const { return view_ != VK_NULL_HANDLE; }

 private:
  void release() noexcept;
  VkDevice device_ = VK_NULL_HANDLE;
  VkBufferView view_ = VK_NULL_HANDLE;
};

}  // namespace linktrack::vk
