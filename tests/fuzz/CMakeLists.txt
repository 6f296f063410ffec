# libFuzzer harnesses of the parsers of user files (tools/fuzz.sh builds and
# runs them). A project of its own, built with clang and
# -fsanitize=fuzzer,address,undefined into build/fuzz, compiling only the core
# sources the parsers need (not the Vulkan stages), so the build stays short.
cmake_minimum_required(VERSION 3.22)
project(linktrack_fuzz LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "the fuzz harnesses need clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc calib3d)
find_package(TinyGLTF REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(urdfdom REQUIRED)
find_package(meshoptimizer REQUIRED)
find_package(Vulkan REQUIRED)  # tracker.h's configuration names the device layer's types

set(ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../..)
set(SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
add_library(linktrack_parsers STATIC
  ${ROOT}/core/src/mesh.cpp ${ROOT}/core/src/arm.cpp ${ROOT}/core/src/camera.cpp ${ROOT}/core/src/tum.cpp
  ${ROOT}/core/src/pose.cpp ${ROOT}/core/src/json_util.cpp ${ROOT}/core/src/tracker_config.cpp
  ${ROOT}/core/src/urdf.cpp ${ROOT}/core/src/kinematics.cpp ${ROOT}/core/src/input_limits.cpp)
target_include_directories(linktrack_parsers PUBLIC ${ROOT}/core/include ${OpenCV_INCLUDE_DIRS} PRIVATE ${ROOT}/core/src)
target_link_libraries(linktrack_parsers PUBLIC Eigen3::Eigen Vulkan::Vulkan ${OpenCV_LIBS} TinyGLTF::TinyGLTF
                      nlohmann_json::nlohmann_json urdfdom::urdfdom_model meshoptimizer::meshoptimizer)
target_compile_options(linktrack_parsers PUBLIC -g -O1 ${SANITIZE} -fsanitize=fuzzer-no-link)
target_link_options(linktrack_parsers PUBLIC ${SANITIZE})

# fuzz_<name>: harness source, and the input file's extension where the parser picks its format by it.
function(linktrack_fuzzer name source ext)
  add_executable(fuzz_${name} ${source})
  target_link_libraries(fuzz_${name} PRIVATE linktrack_parsers)
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  if(ext)
    target_compile_definitions(fuzz_${name} PRIVATE LINKTRACK_FUZZ_EXT="${ext}")
  endif()
endfunction()
linktrack_fuzzer(stl fuzz_mesh.cpp stl)
linktrack_fuzzer(obj fuzz_mesh.cpp obj)
linktrack_fuzzer(gltf fuzz_mesh.cpp gltf)
linktrack_fuzzer(glb fuzz_mesh.cpp glb)
linktrack_fuzzer(arm fuzz_arm.cpp json)
linktrack_fuzzer(urdf fuzz_arm.cpp urdf)
linktrack_fuzzer(camera_json fuzz_camera.cpp json)
linktrack_fuzzer(camera_yaml fuzz_camera.cpp yaml)
linktrack_fuzzer(camera_xml fuzz_camera.cpp xml)
linktrack_fuzzer(tum fuzz_tum.cpp "")
linktrack_fuzzer(tracker_config fuzz_tracker_config.cpp "")
