find_package(GTest REQUIRED)
set(LINKTRACK_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH "the shared folder beside the checkout")
file(GLOB LINKTRACK_CPP_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cpp/*_test.cpp)
add_executable(linktrack_tests ${LINKTRACK_CPP_TESTS} cpp/test_util.cpp cpp/engine_fixtures.cpp)
target_link_libraries(linktrack_tests PRIVATE linktrack::core GTest::gtest_main)
target_include_directories(linktrack_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cpp)
target_compile_definitions(linktrack_tests PRIVATE
  LINKTRACK_SHARED_DIR="${LINKTRACK_SHARED_DIR}"
  LINKTRACK_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data")
include(GoogleTest)
gtest_discover_tests(linktrack_tests DISCOVERY_TIMEOUT 60)
