add_library(linktrack_core
  src/pose.cpp
  src/json_util.cpp
  src/mesh.cpp
  src/arm.cpp
  src/camera.cpp
  src/tum.cpp
  src/sequence.cpp
  src/vk/context.cpp
  src/vk/buffer.cpp
  src/vk/pipeline.cpp
  src/vk/commands.cpp
  src/vk/selftest.cpp
)
add_library(linktrack::core ALIAS linktrack_core)
target_include_directories(linktrack_core
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(linktrack_core
  PUBLIC Eigen3::Eigen Vulkan::Vulkan ${OpenCV_LIBS} Threads::Threads
  PRIVATE linktrack_shaders NLopt::nlopt TinyGLTF::TinyGLTF nlohmann_json::nlohmann_json)
target_include_directories(linktrack_core PUBLIC ${OpenCV_INCLUDE_DIRS})
target_compile_options(linktrack_core PRIVATE -Wall -Wextra -Wno-missing-field-initializers)
