# C++ tools. track_example: the onboard example (a sequence through the
# tracker, per-frame latency and states); tests/consumer builds the same file
# against an installed linktrack (find_package) to check the package.
add_executable(linktrack_track_example track_example.cpp)
target_link_libraries(linktrack_track_example PRIVATE linktrack::core)
set_target_properties(linktrack_track_example PROPERTIES OUTPUT_NAME track_example)
