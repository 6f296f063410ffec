find_package(GTest REQUIRED)
set(LINKTRACK_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH "the shared folder beside the checkout")
file(GLOB LINKTRACK_CPP_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cpp/*_test.cpp)
add_executable(linktrack_tests ${LINKTRACK_CPP_TESTS} cpp/test_util.cpp cpp/engine_fixtures.cpp)
target_link_libraries(linktrack_tests PRIVATE linktrack::core GTest::gtest_main)
target_include_directories(linktrack_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cpp)
# The tests make their own inputs (meshes, arms, images) in memory or in a
# scratch folder; the shared sample comes from LINKTRACK_SHARED_DIR.
target_compile_definitions(linktrack_tests PRIVATE
  LINKTRACK_SHARED_DIR="${LINKTRACK_SHARED_DIR}")
include(GoogleTest)
gtest_discover_tests(linktrack_tests DISCOVERY_TIMEOUT 60)

# ConsumerProject.FindPackage: installs this build into a scratch prefix and
# builds tests/consumer (find_package(linktrack)) against it, then runs the
# example on the shared sample. Opt in with -DLINKTRACK_TEST_CONSUMER=ON or
# LINKTRACK_TEST_CONSUMER=1 in the environment when configuring.
if(DEFINED ENV{LINKTRACK_TEST_CONSUMER} AND "$ENV{LINKTRACK_TEST_CONSUMER}")
  set(LINKTRACK_TEST_CONSUMER_DEFAULT ON)
else()
  set(LINKTRACK_TEST_CONSUMER_DEFAULT OFF)
endif()
option(LINKTRACK_TEST_CONSUMER "Test the installed CMake package with a consumer project (needs LINKTRACK_INSTALL)"
       ${LINKTRACK_TEST_CONSUMER_DEFAULT})
if(LINKTRACK_TEST_CONSUMER AND NOT LINKTRACK_INSTALL)
  message(WARNING "LINKTRACK_TEST_CONSUMER needs LINKTRACK_INSTALL=ON: ConsumerProject.FindPackage is left out")
elseif(LINKTRACK_TEST_CONSUMER)
  add_test(NAME ConsumerProject.FindPackage
    COMMAND ${CMAKE_COMMAND}
      -DLINKTRACK_BUILD_DIR=${CMAKE_BINARY_DIR}
      -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer
      -DCONSUMER_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
      -DGENERATOR=${CMAKE_GENERATOR}
      -DCXX_COMPILER=${CMAKE_CXX_COMPILER}
      -DBUILD_TYPE=${CMAKE_BUILD_TYPE}
      -DSAMPLE_DIR=${LINKTRACK_SHARED_DIR}/data/sample-snake8
      -DFRAMES=8
      -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer_test.cmake)
  set_tests_properties(ConsumerProject.FindPackage PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
endif()
