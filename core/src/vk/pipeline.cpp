#include "linktrack/vk/pipeline.h"

#include <utility>

#include "linktrack/error.h"

namespace linktrack::vk {

namespace {

VkDescriptorType descriptor_type(Binding b) {
  switch (b) {
    case Binding::StorageBuffer: return VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
    case Binding::UniformBuffer: return VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER;
    case Binding::UniformTexelBuffer: return VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER;
    case Binding::StorageTexelBuffer: return VK_DESCRIPTOR_TYPE_STORAGE_TEXEL_BUFFER;
  }
  return VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
}

bool is_texel(Binding b) { return b == Binding::UniformTexelBuffer || b == Binding::StorageTexelBuffer; }

}  // namespace

ComputePipeline::ComputePipeline(const Context& context, const uint32_t* spirv, size_t spirv_bytes,
                                 uint32_t num_buffers, uint32_t push_constant_bytes,
                                 std::string name, const std::vector<SpecConstant>& spec)
    : ComputePipeline(context, spirv, spirv_bytes, std::vector<Binding>(num_buffers, Binding::StorageBuffer),
                      push_constant_bytes, std::move(name), spec) {}

ComputePipeline::ComputePipeline(const Context& context, const uint32_t* spirv, size_t spirv_bytes,
                                 std::vector<Binding> bindings_in, uint32_t push_constant_bytes,
                                 std::string name, const std::vector<SpecConstant>& spec)
    : device_(context.device()), push_bytes_(push_constant_bytes),
      num_buffers_(static_cast<uint32_t>(bindings_in.size())), bindings_(std::move(bindings_in)),
      name_(std::move(name)) {
  const uint32_t num_buffers = num_buffers_;
  try {
    VkShaderModuleCreateInfo smci{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
    smci.codeSize = spirv_bytes;
    smci.pCode = spirv;
    check(vkCreateShaderModule(device_, &smci, nullptr, &module_), "vkCreateShaderModule");

    std::vector<VkDescriptorSetLayoutBinding> bindings(num_buffers);
    for (uint32_t i = 0; i < num_buffers; ++i) {
      bindings[i] = {};
      bindings[i].binding = i;
      bindings[i].descriptorType = descriptor_type(bindings_[i]);
      bindings[i].descriptorCount = 1;
      bindings[i].stageFlags = VK_SHADER_STAGE_COMPUTE_BIT;
    }
    VkDescriptorSetLayoutCreateInfo dslci{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
    dslci.bindingCount = num_buffers;
    dslci.pBindings = bindings.data();
    check(vkCreateDescriptorSetLayout(device_, &dslci, nullptr, &set_layout_),
          "vkCreateDescriptorSetLayout");

    VkPushConstantRange range{VK_SHADER_STAGE_COMPUTE_BIT, 0, push_constant_bytes};
    VkPipelineLayoutCreateInfo plci{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
    plci.setLayoutCount = 1;
    plci.pSetLayouts = &set_layout_;
    plci.pushConstantRangeCount = push_constant_bytes ? 1 : 0;
    plci.pPushConstantRanges = &range;
    check(vkCreatePipelineLayout(device_, &plci, nullptr, &layout_), "vkCreatePipelineLayout");

    std::vector<VkSpecializationMapEntry> entries;
    std::vector<uint32_t> values;
    for (const auto& s : spec) {
      entries.push_back({s.id, static_cast<uint32_t>(values.size() * 4), 4});
      values.push_back(s.value);
    }
    VkSpecializationInfo si{static_cast<uint32_t>(entries.size()), entries.data(),
                            values.size() * 4, values.data()};
    VkComputePipelineCreateInfo cpci{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
    cpci.stage.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
    cpci.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
    cpci.stage.module = module_;
    cpci.stage.pName = "main";
    cpci.stage.pSpecializationInfo = spec.empty() ? nullptr : &si;
    cpci.layout = layout_;
    check(vkCreateComputePipelines(device_, VK_NULL_HANDLE, 1, &cpci, nullptr, &pipeline_),
          ("vkCreateComputePipelines (" + name_ + ")").c_str());

    std::vector<VkDescriptorPoolSize> sizes;
    for (Binding b : bindings_) sizes.push_back({descriptor_type(b), 1});
    if (sizes.empty()) sizes.push_back({VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1});
    VkDescriptorPoolCreateInfo dpci{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
    dpci.maxSets = 1;
    dpci.poolSizeCount = static_cast<uint32_t>(sizes.size());
    dpci.pPoolSizes = sizes.data();
    check(vkCreateDescriptorPool(device_, &dpci, nullptr, &pool_), "vkCreateDescriptorPool");
    VkDescriptorSetAllocateInfo dsai{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
    dsai.descriptorPool = pool_;
    dsai.descriptorSetCount = 1;
    dsai.pSetLayouts = &set_layout_;
    check(vkAllocateDescriptorSets(device_, &dsai, &set_), "vkAllocateDescriptorSets");
  } catch (...) {
    release();
    throw;
  }
}

void ComputePipeline::bind(uint32_t binding, const Buffer& buffer) {
  if (binding >= num_buffers_ || is_texel(bindings_[binding]))
    throw DeviceError("pipeline " + name_ + " has no buffer binding " + std::to_string(binding));
  VkDescriptorBufferInfo bi{buffer.handle(), 0, VK_WHOLE_SIZE};
  VkWriteDescriptorSet w{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
  w.dstSet = set_;
  w.dstBinding = binding;
  w.descriptorCount = 1;
  w.descriptorType = descriptor_type(bindings_[binding]);
  w.pBufferInfo = &bi;
  vkUpdateDescriptorSets(device_, 1, &w, 0, nullptr);
}

void ComputePipeline::bind(uint32_t binding, const BufferView& view) {
  if (binding >= num_buffers_ || !is_texel(bindings_[binding]))
    throw DeviceError("pipeline " + name_ + " has no texel-buffer binding " + std::to_string(binding));
  VkBufferView v = view.handle();
  VkWriteDescriptorSet w{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
  w.dstSet = set_;
  w.dstBinding = binding;
  w.descriptorCount = 1;
  w.descriptorType = descriptor_type(bindings_[binding]);
  w.pTexelBufferView = &v;
  vkUpdateDescriptorSets(device_, 1, &w, 0, nullptr);
}

void ComputePipeline::release() noexcept {
  if (!device_) return;
  if (pool_) vkDestroyDescriptorPool(device_, pool_, nullptr);
  if (pipeline_) vkDestroyPipeline(device_, pipeline_, nullptr);
  if (layout_) vkDestroyPipelineLayout(device_, layout_, nullptr);
  if (set_layout_) vkDestroyDescriptorSetLayout(device_, set_layout_, nullptr);
  if (module_) vkDestroyShaderModule(device_, module_, nullptr);
  pool_ = VK_NULL_HANDLE;
  pipeline_ = VK_NULL_HANDLE;
  layout_ = VK_NULL_HANDLE;
  set_layout_ = VK_NULL_HANDLE;
  module_ = VK_NULL_HANDLE;
  set_ = VK_NULL_HANDLE;
}

ComputePipeline::~ComputePipeline() { release(); }

ComputePipeline::ComputePipeline(ComputePipeline&& o) noexcept { *this = std::move(o); }

ComputePipeline& ComputePipeline::operator=(ComputePipeline&& o) noexcept {
  if (this != &o) {
    release();
    device_ = std::exchange(o.device_, VK_NULL_HANDLE);
    module_ = std::exchange(o.module_, VK_NULL_HANDLE);
    set_layout_ = std::exchange(o.set_layout_, VK_NULL_HANDLE);
    layout_ = std::exchange(o.layout_, VK_NULL_HANDLE);
    pipeline_ = std::exchange(o.pipeline_, VK_NULL_HANDLE);
    pool_ = std::exchange(o.pool_, VK_NULL_HANDLE);
    set_ = std::exchange(o.set_, VK_NULL_HANDLE);
    push_bytes_ = o.push_bytes_;
    num_buffers_ = o.num_buffers_;
    bindings_ = std::move(o.bindings_);
    name_ = std::move(o.name_);
  }
  return *this;
}

}  // namespace linktrack::vk
