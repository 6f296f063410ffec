# linktrack: every link of a multi-link arm from one camera and its CAD models.
# One C++ library (core/), compute shaders compiled to SPIR-V at build time and
# embedded (shaders/), the Python module (python/), tests and tools.
cmake_minimum_required(VERSION 3.22)
project(linktrack VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(LINKTRACK_BUILD_TESTS "Build the C++ tests" ON)
option(LINKTRACK_BUILD_PYTHON "Build the Python module" ON)
option(LINKTRACK_BUILD_TOOLS "Build the C++ tools and example" ON)
# Wheel builds (scikit-build) install the Python module only; plain builds
# install the C++ library and its CMake package (see core/CMakeLists.txt).
if(SKBUILD)
  set(LINKTRACK_INSTALL_DEFAULT OFF)
else()
  set(LINKTRACK_INSTALL_DEFAULT ON)
endif()
option(LINKTRACK_INSTALL "Install the C++ library, its headers and the CMake package (find_package(linktrack))"
       ${LINKTRACK_INSTALL_DEFAULT})

find_package(Vulkan REQUIRED)
find_program(GLSLANG_VALIDATOR NAMES glslangValidator glslang REQUIRED
             DOC "glslang's compiler (Debian package glslang-tools)")
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d)
find_package(NLopt REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(urdfdom REQUIRED)  # URDF robots (Debian liburdfdom-dev)
find_package(Threads REQUIRED)

include(cmake/shaders.cmake)
add_subdirectory(shaders)
add_subdirectory(core)

if(LINKTRACK_BUILD_PYTHON)
  add_subdirectory(python)
endif()
if(LINKTRACK_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(LINKTRACK_BUILD_TOOLS)
  add_subdirectory(tools)
endif()
