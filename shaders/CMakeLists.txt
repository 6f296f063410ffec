# Every compute shader of the library; see README.md here for their bindings.
linktrack_add_shaders(TARGET linktrack_shaders
  SOURCES
    add_arrays.comp
  DEPENDS
    ${CMAKE_CURRENT_SOURCE_DIR}/common/layout.glsl
)
