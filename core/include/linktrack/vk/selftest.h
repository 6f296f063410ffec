// The Vulkan layer's self-test kernel: element-wise sum of two arrays on the
// device. Used by tests and by `linktrack devices --check` to prove that a
// device really runs compute shaders.
#pragma once

#include <vector>

#include "linktrack/vk/context.h"

namespace linktrack::vk {

std::vector<float> add_arrays(const Context& context, const std::vector<float>& a,
                              const std::vector<float>& b);

}  // namespace linktrack::vk
