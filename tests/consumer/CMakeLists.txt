# A standalone project that uses an installed linktrack the way another
# project would: find_package, then link linktrack::core. It builds the C++
# example tools/track_example.cpp. The ctest ConsumerProject.FindPackage
# (tests/CMakeLists.txt) installs the build, then configures this with
#   cmake -S tests/consumer -B <dir> -Dlinktrack_DIR=<prefix>/lib/cmake/linktrack
# (or -DCMAKE_PREFIX_PATH=<prefix>).
cmake_minimum_required(VERSION 3.22)
project(linktrack_consumer LANGUAGES CXX)

find_package(linktrack 0.1 REQUIRED)

set(LINKTRACK_EXAMPLE_SOURCE "${CMAKE_CURRENT_SOURCE_DIR}/../../tools/track_example.cpp"
    CACHE FILEPATH "the example program to build")
add_executable(track_example ${LINKTRACK_EXAMPLE_SOURCE})
# Nothing else: include paths, C++17 and the dependencies come with the target.
target_link_libraries(track_example PRIVATE linktrack::core)

# The README's C++ block, compiled as printed (so that it cannot rot).
file(READ "${CMAKE_CURRENT_SOURCE_DIR}/../../README.md" readme)
string(REGEX MATCH "```cpp\n([^`]*)```" block "${readme}")
if(NOT CMAKE_MATCH_1)
  message(FATAL_ERROR "README.md has no ```cpp block")
endif()
file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/readme_example.cpp" "${CMAKE_MATCH_1}")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/../../README.md")
add_executable(readme_example "${CMAKE_CURRENT_BINARY_DIR}/readme_example.cpp")
target_link_libraries(readme_example PRIVATE linktrack::core)
