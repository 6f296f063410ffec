#include "linktrack/vk/selftest.h"

#include "linktrack/error.h"
#include "linktrack/spv/add_arrays.spv.h"
#include "linktrack/vk/buffer.h"
#include "linktrack/vk/commands.h"
#include "linktrack/vk/pipeline.h"

namespace linktrack::vk {

std::vector<float> add_arrays(const Context& context, const std::vector<float>& a,
                              const std::vector<float>& b) {
  if (a.size() != b.size()) throw Error("add_arrays: arrays differ in length");
  const size_t bytes = a.size() * sizeof(float);
  Buffer ba(context, bytes), bb(context, bytes), bc(context, bytes);
  ba.copy_from_cpu(a);
  bb.copy_from_cpu(b);
  ComputePipeline p(context, kAddArraysSpv, sizeof kAddArraysSpv, 3, sizeof(uint32_t), "add_arrays");
  p.bind(0, ba);
  p.bind(1, bb);
  p.bind(2, bc);
  CommandBuffer cmd(context);
  cmd.begin();
  const uint32_t n = static_cast<uint32_t>(a.size());
  cmd.dispatch(p, (n + 63) / 64, 1, 1, &n, sizeof n);
  cmd.submit_and_wait();
  std::vector<float> out(a.size());
  bc.copy_to_cpu(out);
  return out;
}

}  // namespace linktrack::vk
