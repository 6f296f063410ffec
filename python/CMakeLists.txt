# The Python module linktrack._core: thin pybind11 bindings over linktrack::core.
find_package(Python 3.8 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)
file(GLOB LINKTRACK_BINDINGS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bindings/*.cpp)
pybind11_add_module(_core MODULE ${LINKTRACK_BINDINGS})
target_link_libraries(_core PRIVATE linktrack::core)
target_compile_options(_core PRIVATE -Wall)
if(SKBUILD)
  install(TARGETS _core LIBRARY DESTINATION linktrack)
else()
  # Plain CMake builds make an importable package in the build folder: the
  # module beside links to the package's sources, so that
  # PYTHONPATH=<build>/python runs the working tree without installing it.
  set(pkg ${CMAKE_BINARY_DIR}/python/linktrack)
  file(MAKE_DIRECTORY ${pkg})
  file(GLOB LINKTRACK_PY CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/linktrack/*)
  foreach(f ${LINKTRACK_PY})
    get_filename_component(n ${f} NAME)
    if(NOT n STREQUAL "__pycache__")
      file(CREATE_LINK ${f} ${pkg}/${n} SYMBOLIC)
    endif()
  endforeach()
  set_target_properties(_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${pkg})
endif()
