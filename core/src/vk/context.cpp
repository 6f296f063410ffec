#include "linktrack/vk/context.h"

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <utility>

#include "linktrack/error.h"

namespace linktrack::vk {

namespace {

const char* kNoDriver =
    "no Vulkan device found: install Mesa's CPU driver lavapipe "
    "(apt-get install mesa-vulkan-drivers libvulkan1) or a GPU driver";

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

std::string type_name(VkPhysicalDeviceType t) {
  switch (t) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return "discrete";
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return "integrated";
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return "virtual";
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return "cpu";
    default: return "other";
  }
}

// Lower is better: discrete, integrated, virtual, cpu.
int type_rank(VkPhysicalDeviceType t) {
  switch (t) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return 0;
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return 1;
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return 2;
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return 3;
    default: return 4;
  }
}

bool has_layer(const char* name) {
  uint32_t n = 0;
  vkEnumerateInstanceLayerProperties(&n, nullptr);
  std::vector<VkLayerProperties> layers(n);
  vkEnumerateInstanceLayerProperties(&n, layers.data());
  for (const auto& l : layers)
    if (std::strcmp(l.layerName, name) == 0) return true;
  return false;
}

VkInstance make_instance(bool validation) {
  VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
  app.pApplicationName = "linktrack";
  app.apiVersion = VK_API_VERSION_1_2;  // shaders are SPIR-V 1.5 (dynamically uniform subgroupBroadcast)
  VkInstanceCreateInfo ci{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
  ci.pApplicationInfo = &app;
  const char* layer = "VK_LAYER_KHRONOS_validation";
  if (validation && has_layer(layer)) {
    ci.enabledLayerCount = 1;
    ci.ppEnabledLayerNames = &layer;
  }
  VkInstance instance = VK_NULL_HANDLE;
  VkResult r = vkCreateInstance(&ci, nullptr, &instance);
  if (r == VK_ERROR_INCOMPATIBLE_DRIVER || r == VK_ERROR_INITIALIZATION_FAILED)
    throw DeviceError(kNoDriver);
  check(r, "vkCreateInstance");
  return instance;
}

std::vector<VkPhysicalDevice> physical_devices(VkInstance instance) {
  uint32_t n = 0;
  check(vkEnumeratePhysicalDevices(instance, &n, nullptr), "vkEnumeratePhysicalDevices");
  std::vector<VkPhysicalDevice> devices(n);
  if (n) check(vkEnumeratePhysicalDevices(instance, &n, devices.data()), "vkEnumeratePhysicalDevices");
  return devices;
}

DeviceInfo describe(VkPhysicalDevice pd) {
  VkPhysicalDeviceSubgroupProperties sub{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SUBGROUP_PROPERTIES};
  VkPhysicalDeviceDriverProperties drv{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DRIVER_PROPERTIES};
  sub.pNext = &drv;
  VkPhysicalDeviceProperties2 p2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
  p2.pNext = &sub;
  vkGetPhysicalDeviceProperties2(pd, &p2);
  const auto& p = p2.properties;
  DeviceInfo info;
  info.name = p.deviceName;
  info.type = type_name(p.deviceType);
  info.driver = std::string(drv.driverName) + " " + drv.driverInfo;
  info.vendor_id = p.vendorID;
  info.device_id = p.deviceID;
  std::ostringstream v;
  v << VK_VERSION_MAJOR(p.apiVersion) << "." << VK_VERSION_MINOR(p.apiVersion) << "."
    << VK_VERSION_PATCH(p.apiVersion);
  info.api_version = v.str();
  info.subgroup_size = sub.subgroupSize;
  return info;
}

int compute_queue_family(VkPhysicalDevice pd) {
  uint32_t n = 0;
  vkGetPhysicalDeviceQueueFamilyProperties(pd, &n, nullptr);
  std::vector<VkQueueFamilyProperties> families(n);
  vkGetPhysicalDeviceQueueFamilyProperties(pd, &n, families.data());
  for (uint32_t i = 0; i < n; ++i)
    if (families[i].queueFlags & VK_QUEUE_COMPUTE_BIT) return static_cast<int>(i);
  return -1;
}

}  // namespace

void check(VkResult result, const char* what) {
  if (result != VK_SUCCESS)
    throw DeviceError(std::string("Vulkan call ") + what + " failed with VkResult " +
                      std::to_string(static_cast<int>(result)));
}

std::vector<DeviceInfo> list_devices() {
  VkInstance instance = make_instance(false);
  std::vector<DeviceInfo> out;
  try {
    for (VkPhysicalDevice pd : physical_devices(instance)) out.push_back(describe(pd));
  } catch (...) {
    vkDestroyInstance(instance, nullptr);
    throw;
  }
  vkDestroyInstance(instance, nullptr);
  return out;
}

Context::Context(const ContextOptions& options) {
  instance_ = make_instance(options.validation);
  try {
    std::vector<VkPhysicalDevice> devices = physical_devices(instance_);
    if (devices.empty()) throw DeviceError(kNoDriver);

    std::string wanted = options.device_name;
    const char* env = std::getenv("LINKTRACK_VK_DEVICE");
    if (wanted.empty() && env) wanted = env;

    int best = -1, best_rank = 1 << 30;
    std::string names;
    for (size_t i = 0; i < devices.size(); ++i) {
      VkPhysicalDeviceProperties p;
      vkGetPhysicalDeviceProperties(devices[i], &p);
      names += (names.empty() ? "" : ", ") + std::string(p.deviceName);
      if (compute_queue_family(devices[i]) < 0) continue;
      if (!wanted.empty()) {
        if (lower(p.deviceName).find(lower(wanted)) != std::string::npos && best < 0)
          best = static_cast<int>(i);
        continue;
      }
      int rank = type_rank(p.deviceType);
      if (rank < best_rank) best = static_cast<int>(i), best_rank = rank;
    }
    if (best < 0) {
      if (!wanted.empty())
        throw DeviceError("no Vulkan device with a compute queue matches '" + wanted +
                          "' (from " + (options.device_name.empty() ? "LINKTRACK_VK_DEVICE" : "the device option") +
                          "); devices: " + names);
      throw DeviceError(kNoDriver);
    }
    physical_ = devices[best];
    info_ = describe(physical_);
    VkPhysicalDeviceProperties props;
    vkGetPhysicalDeviceProperties(physical_, &props);
    limits_ = props.limits;
    vkGetPhysicalDeviceMemoryProperties(physical_, &memory_);
    queue_family_ = static_cast<uint32_t>(compute_queue_family(physical_));

    float priority = 1.0f;
    VkDeviceQueueCreateInfo qci{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
    qci.queueFamilyIndex = queue_family_;
    qci.queueCount = 1;
    qci.pQueuePriorities = &priority;
    VkDeviceCreateInfo dci{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
    dci.queueCreateInfoCount = 1;
    dci.pQueueCreateInfos = &qci;
    check(vkCreateDevice(physical_, &dci, nullptr, &device_), "vkCreateDevice");
    vkGetDeviceQueue(device_, queue_family_, 0, &queue_);

    VkCommandPoolCreateInfo pci{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
    pci.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
    pci.queueFamilyIndex = queue_family_;
    check(vkCreateCommandPool(device_, &pci, nullptr, &pool_), "vkCreateCommandPool");
  } catch (...) {
    release();
    throw;
  }
}

uint32_t Context::memory_type(uint32_t type_bits, VkMemoryPropertyFlags required,
                              VkMemoryPropertyFlags preferred) const {
  int best = -1, best_score = -1;
  for (uint32_t i = 0; i < memory_.memoryTypeCount; ++i) {
    if (!(type_bits & (1u << i))) continue;
    VkMemoryPropertyFlags f = memory_.memoryTypes[i].propertyFlags;
    if ((f & required) != required) continue;
    int score = __builtin_popcount(f & preferred);
    if (score > best_score) best = static_cast<int>(i), best_score = score;
  }
  if (best < 0) throw DeviceError("the Vulkan device offers no host-visible memory for buffers");
  return static_cast<uint32_t>(best);
}

void Context::release() noexcept {
  if (device_) {
    vkDeviceWaitIdle(device_);
    if (pool_) vkDestroyCommandPool(device_, pool_, nullptr);
    vkDestroyDevice(device_, nullptr);
  }
  if (instance_) vkDestroyInstance(instance_, nullptr);
  instance_ = VK_NULL_HANDLE;
  device_ = VK_NULL_HANDLE;
  pool_ = VK_NULL_HANDLE;
}

Context::~Context() { release(); }

Context::Context(Context&& o) noexcept { *this = std::move(o); }

Context& Context::operator=(Context&& o) noexcept {
  if (this != &o) {
    release();
    instance_ = std::exchange(o.instance_, VK_NULL_HANDLE);
    physical_ = std::exchange(o.physical_, VK_NULL_HANDLE);
    device_ = std::exchange(o.device_, VK_NULL_HANDLE);
    queue_ = std::exchange(o.queue_, VK_NULL_HANDLE);
    pool_ = std::exchange(o.pool_, VK_NULL_HANDLE);
    queue_family_ = o.queue_family_;
    info_ = std::move(o.info_);
    limits_ = o.limits_;
    memory_ = o.memory_;
  }
  return *this;
}

}  // namespace linktrack::vk
