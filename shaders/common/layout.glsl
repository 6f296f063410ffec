// Shared GLSL declarations. C++ mirrors of these structs live in
// core/src/vk/gpu_structs.h with static_asserts on their sizes.
#ifndef LINKTRACK_LAYOUT_GLSL
#define LINKTRACK_LAYOUT_GLSL
#endif
