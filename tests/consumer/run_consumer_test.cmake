# The ctest ConsumerProject.FindPackage, as a CMake script (cmake -P):
# installs the linktrack build into a fresh prefix, checks the exported
# targets file, configures and builds tests/consumer against the install
# (find_package(linktrack)), then runs the example on the shared sample when
# it is there (a few frames), else only builds it.
#   -DLINKTRACK_BUILD_DIR=  the linktrack build folder (built)
#   -DWORK_DIR=             scratch folder (emptied first)
#   -DCONSUMER_SOURCE_DIR=  tests/consumer
#   -DGENERATOR= -DCXX_COMPILER= -DBUILD_TYPE=   as the linktrack build
#   -DSAMPLE_DIR=           the sample sequence (optional)   -DFRAMES=  frames to track
foreach(v LINKTRACK_BUILD_DIR WORK_DIR CONSUMER_SOURCE_DIR GENERATOR)
  if(NOT DEFINED ${v})
    message(FATAL_ERROR "run_consumer_test.cmake: -D${v}=... is missing")
  endif()
endforeach()
if(NOT FRAMES)
  set(FRAMES 8)
endif()

function(run what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${what} failed (exit ${rc}):\n${out}")
  endif()
  set(LAST_OUTPUT "${out}" PARENT_SCOPE)
endfunction()

file(REMOVE_RECURSE ${WORK_DIR})
set(prefix ${WORK_DIR}/prefix)
string(TIMESTAMP t0 "%s")
run("installing ${LINKTRACK_BUILD_DIR}" ${CMAKE_COMMAND} --install ${LINKTRACK_BUILD_DIR} --prefix ${prefix})

file(GLOB_RECURSE config ${prefix}/*/linktrackConfig.cmake)
if(NOT config)
  message(FATAL_ERROR "no linktrackConfig.cmake under ${prefix}: the install rules did not run (LINKTRACK_INSTALL=OFF?)")
endif()
get_filename_component(config_dir ${config} DIRECTORY)
foreach(f linktrackConfigVersion.cmake linktrackTargets.cmake)
  if(NOT EXISTS ${config_dir}/${f})
    message(FATAL_ERROR "${config_dir}/${f} was not installed")
  endif()
endforeach()
if(NOT EXISTS ${prefix}/include/linktrack/tracker.h OR NOT EXISTS ${prefix}/include/linktrack/vk/context.h
   OR NOT EXISTS ${prefix}/include/linktrack/contours_impl.h)
  message(FATAL_ERROR "the public headers (linktrack/*.h, linktrack/vk/*.h) were not installed under ${prefix}/include")
endif()
# The export must not point back into the build or name build-only targets.
file(GLOB targets_files ${config_dir}/linktrackTargets*.cmake)
foreach(f ${targets_files})
  file(READ ${f} text)
  foreach(bad linktrack_shaders nlohmann_json ${LINKTRACK_BUILD_DIR})
    string(FIND "${text}" "${bad}" at)
    if(NOT at EQUAL -1)
      message(FATAL_ERROR "${f} mentions '${bad}': a build-only dependency leaked into the export")
    endif()
  endforeach()
endforeach()

set(build ${WORK_DIR}/build)
set(extra)
if(CXX_COMPILER)
  list(APPEND extra -DCMAKE_CXX_COMPILER=${CXX_COMPILER})
endif()
if(BUILD_TYPE)
  list(APPEND extra -DCMAKE_BUILD_TYPE=${BUILD_TYPE})
endif()
run("configuring the consumer project" ${CMAKE_COMMAND} -S ${CONSUMER_SOURCE_DIR} -B ${build} -G ${GENERATOR}
    -Dlinktrack_DIR=${config_dir} ${extra})
run("building the consumer project" ${CMAKE_COMMAND} --build ${build})
find_program(example track_example PATHS ${build} NO_DEFAULT_PATH REQUIRED)
string(TIMESTAMP t1 "%s")
math(EXPR build_s "${t1} - ${t0}")
message(STATUS "installed, configured and built against ${config_dir} in ${build_s} s")

if(SAMPLE_DIR AND EXISTS ${SAMPLE_DIR}/sequence.json)
  run("track_example on ${SAMPLE_DIR}" ${example} ${SAMPLE_DIR} --frames ${FRAMES})
  message(STATUS "track_example ${SAMPLE_DIR} --frames ${FRAMES}:\n${LAST_OUTPUT}")
  if(NOT LAST_OUTPUT MATCHES "median latency [0-9.]+ ms per frame over ${FRAMES} frames")
    message(FATAL_ERROR "track_example did not report the median latency over ${FRAMES} frames")
  endif()
else()
  run("track_example --help" ${example} --help)
  message(STATUS "no sample sequence (${SAMPLE_DIR}): built the example, did not run it")
endif()
