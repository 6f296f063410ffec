# One concept per file under src/ (vk/: the Vulkan layer, cpu/: reference kernels).
file(GLOB_RECURSE LINKTRACK_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(linktrack_core ${LINKTRACK_CORE_SOURCES})
add_library(linktrack::core ALIAS linktrack_core)
target_include_directories(linktrack_core
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(linktrack_core
  PUBLIC Eigen3::Eigen Vulkan::Vulkan ${OpenCV_LIBS} Threads::Threads
  PRIVATE linktrack_shaders NLopt::nlopt TinyGLTF::TinyGLTF nlohmann_json::nlohmann_json)
target_include_directories(linktrack_core PUBLIC ${OpenCV_INCLUDE_DIRS})
target_compile_options(linktrack_core PRIVATE -Wall -Wextra -Wno-missing-field-initializers)
