# One concept per file under src/ (vk/: the Vulkan layer, cpu/: reference kernels).
file(GLOB_RECURSE LINKTRACK_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(linktrack_core ${LINKTRACK_CORE_SOURCES})
# Simplifies link meshes above a face budget at load (Debian libmeshoptimizer-dev ships the CMake package).
find_package(meshoptimizer REQUIRED)
add_library(linktrack::core ALIAS linktrack_core)
target_include_directories(linktrack_core
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(linktrack_core
  PUBLIC Eigen3::Eigen Vulkan::Vulkan ${OpenCV_LIBS} Threads::Threads
  PRIVATE $<BUILD_INTERFACE:linktrack_shaders> NLopt::nlopt TinyGLTF::TinyGLTF urdfdom::urdfdom_model meshoptimizer::meshoptimizer $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
target_include_directories(linktrack_core PUBLIC ${OpenCV_INCLUDE_DIRS})
target_compile_options(linktrack_core PRIVATE -Wall -Wextra -Wno-missing-field-initializers)
target_compile_features(linktrack_core PUBLIC cxx_std_17)  # the headers need C++17; consumers get it too

# Install (find_package(linktrack) from another CMake project): the static
# library as linktrack::core, the public headers and the package files. The
# shader target and the header-only JSON library are build-time only
# ($<BUILD_INTERFACE:...> above); NLopt and TinyGLTF stay link dependencies of
# the static library, so linktrackConfig.cmake finds them as well (meshoptimizer too).
if(LINKTRACK_INSTALL)
  include(GNUInstallDirs)
  include(CMakePackageConfigHelpers)
  set_target_properties(linktrack_core PROPERTIES EXPORT_NAME core)
  install(TARGETS linktrack_core EXPORT linktrackTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY include/linktrack DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
  set(LINKTRACK_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/linktrack)
  install(EXPORT linktrackTargets NAMESPACE linktrack:: FILE linktrackTargets.cmake DESTINATION ${LINKTRACK_CMAKE_DIR})
  configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/linktrackConfig.cmake.in
    ${CMAKE_CURRENT_BINARY_DIR}/linktrackConfig.cmake INSTALL_DESTINATION ${LINKTRACK_CMAKE_DIR})
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/linktrackConfigVersion.cmake
    VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/linktrackConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/linktrackConfigVersion.cmake
    DESTINATION ${LINKTRACK_CMAKE_DIR})
endif()
