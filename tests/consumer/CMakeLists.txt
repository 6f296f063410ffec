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
