#include "linktrack/vk/buffer_view.h"

#include <utility>

namespace linktrack::vk {

BufferView::BufferView(const Context& context, const Buffer& buffer, VkFormat format)
    : device_(context.device()) {
  VkBufferViewCreateInfo ci{VK_STRUCTURE_TYPE_BUFFER_VIEW_CREATE_INFO};
  ci.buffer = buffer.handle();
  ci.format = format;
  ci.offset = 0;
  ci.range = VK_WHOLE_SIZE;
  check(vkCreateBufferView(device_, &ci, nullptr, &view_), "vkCreateBufferView");
}

void BufferView::release() noexcept {
  if (device_ && view_) vkDestroyBufferView(device_, view_, nullptr);
  view_ = VK_NULL_HANDLE;
}

BufferView::~BufferView() { release(); }

BufferView::BufferView(BufferView&& o) noexcept { *this = std::move(o); }

BufferView& BufferView::operator=(BufferView&& o) noexcept {
  if (this != &o) {
    release();
    device_ = std::exchange(o.device_, VK_NULL_HANDLE);
    view_ = std::exchange(o.view_, VK_NULL_HANDLE);
  }
  return *this;
}

}  // namespace linktrack::vk
