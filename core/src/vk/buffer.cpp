#include "linktrack/vk/buffer.h"

#include <algorithm>
#include <cstring>
#include <utility>

#include "linktrack/error.h"

namespace linktrack::vk {

Buffer::Buffer(const Context& context, size_t bytes) : device_(context.device()) {
  size_ = std::max<size_t>(bytes, 16);
  VkBufferCreateInfo bci{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  bci.size = size_;
  bci.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT |
              VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT | VK_BUFFER_USAGE_STORAGE_TEXEL_BUFFER_BIT |
              VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;
  bci.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
  check(vkCreateBuffer(device_, &bci, nullptr, &buffer_), "vkCreateBuffer");
  try {
    VkMemoryRequirements req;
    vkGetBufferMemoryRequirements(device_, buffer_, &req);
    const VkMemoryPropertyFlags required = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT;
    const VkMemoryPropertyFlags preferred = VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT |
                                            VK_MEMORY_PROPERTY_HOST_COHERENT_BIT |
                                            VK_MEMORY_PROPERTY_HOST_CACHED_BIT;
    uint32_t type = context.memory_type(req.memoryTypeBits, required, preferred);
    VkPhysicalDeviceMemoryProperties mp;
    vkGetPhysicalDeviceMemoryProperties(context.physical_device(), &mp);
    coherent_ = mp.memoryTypes[type].propertyFlags & VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
    atom_ = context.limits().nonCoherentAtomSize;
    VkMemoryAllocateInfo mai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
    mai.allocationSize = req.size;
    mai.memoryTypeIndex = type;
    check(vkAllocateMemory(device_, &mai, nullptr, &memory_), "vkAllocateMemory");
    check(vkBindBufferMemory(device_, buffer_, memory_, 0), "vkBindBufferMemory");
    check(vkMapMemory(device_, memory_, 0, VK_WHOLE_SIZE, 0, &mapped_), "vkMapMemory");
  } catch (...) {
    release();
    throw;
  }
}

void Buffer::copy_from_cpu(const void* data, size_t bytes, size_t offset) {
  if (offset + bytes > size_) throw DeviceError("Buffer::copy_from_cpu past the end of the buffer");
  if (bytes == 0) return;  // memcpy's pointers must be valid even for no bytes (an empty vector's data() may be null)
  std::memcpy(static_cast<char*>(mapped_) + offset, data, bytes);
  if (!coherent_) {
    VkMappedMemoryRange r{VK_STRUCTURE_TYPE_MAPPED_MEMORY_RANGE};
    r.memory = memory_;
    r.size = VK_WHOLE_SIZE;
    vkFlushMappedMemoryRanges(device_, 1, &r);
  }
}

void Buffer::copy_to_cpu(void* data, size_t bytes, size_t offset) const {
  if (offset + bytes > size_) throw DeviceError("Buffer::copy_to_cpu past the end of the buffer");
  if (bytes == 0) return;
  if (!coherent_) {
    VkMappedMemoryRange r{VK_STRUCTURE_TYPE_MAPPED_MEMORY_RANGE};
    r.memory = memory_;
    r.size = VK_WHOLE_SIZE;
    vkInvalidateMappedMemoryRanges(device_, 1, &r);
  }
  std::memcpy(data, static_cast<const char*>(mapped_) + offset, bytes);
}

void Buffer::zero(size_t bytes) {
  std::vector<char> z(bytes ? bytes : size_, 0);
  copy_from_cpu(z.data(), z.size());
}

void Buffer::reserve(const Context& context, size_t bytes) {
  if (valid() && size_ >= bytes) return;
  *this = Buffer(context, bytes);
}

void Buffer::release() noexcept {
  if (!device_) return;
  if (mapped_) vkUnmapMemory(device_, memory_);
  if (buffer_) vkDestroyBuffer(device_, buffer_, nullptr);
  if (memory_) vkFreeMemory(device_, memory_, nullptr);
  mapped_ = nullptr;
  buffer_ = VK_NULL_HANDLE;
  memory_ = VK_NULL_HANDLE;
}

Buffer::~Buffer() { release(); }

Buffer::Buffer(Buffer&& o) noexcept { *this = std::move(o); }

Buffer& Buffer::operator=(Buffer&& o) noexcept {
  if (this != &o) {
    release();
    device_ = std::exchange(o.device_, VK_NULL_HANDLE);
    buffer_ = std::exchange(o.buffer_, VK_NULL_HANDLE);
    memory_ = std::exchange(o.memory_, VK_NULL_HANDLE);
    mapped_ = std::exchange(o.mapped_, nullptr);
    size_ = std::exchange(o.size_, 0);
    coherent_ = o.coherent_;
    atom_ = o.atom_;
  }
  return *this;
}

}  // namespace linktrack::vk
