#include "common.h"
#include "linktrack/vk/context.h"
#include "linktrack/vk/selftest.h"

namespace linktrack::py_bind {

void bind_vk(py::module_& m) {
  m.def("vulkan_devices", [] {
    py::list out;
    for (const auto& d : vk::list_devices()) {
      py::dict e;
      e["name"] = d.name;
      e["type"] = d.type;
      e["driver"] = d.driver;
      e["api_version"] = d.api_version;
      e["vendor_id"] = d.vendor_id;
      e["device_id"] = d.device_id;
      e["subgroup_size"] = d.subgroup_size;
      out.append(e);
    }
    return out;
  }, "The Vulkan devices the loader offers: a list of dicts (name, type, driver, api_version, ...).");

  m.def("vulkan_selftest", [](const std::string& device) {
    std::vector<float> a(4099), b(4099), c;
    for (size_t i = 0; i < a.size(); ++i) a[i] = static_cast<float>(i), b[i] = 0.5f * static_cast<float>(i);
    std::string name;
    {
      py::gil_scoped_release release;
      vk::ContextOptions o;
      o.device_name = device;
      vk::Context ctx(o);
      name = ctx.info().name;
      c = vk::add_arrays(ctx, a, b);
    }
    for (size_t i = 0; i < a.size(); ++i)
      if (c[i] != a[i] + b[i]) throw DeviceError("device " + name + " computed a wrong sum at element " + std::to_string(i));
    return name;
  }, py::arg("device") = "",
     "Runs a compute shader (array addition) on the chosen device, checks it against the CPU, "
     "and returns the device's name.");
}

}  // namespace linktrack::py_bind
