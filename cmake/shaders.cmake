# linktrack_add_shaders(TARGET target SOURCES a.comp b.comp ...)
# Compiles each GLSL compute shader to SPIR-V with glslangValidator into the
# build folder as a C header (`uint32_t k<Name>Spv[]`), and makes an INTERFACE
# target whose include path reaches them. Nothing generated is committed and
# nothing is looked up on disk at run time.
function(linktrack_add_shaders)
  cmake_parse_arguments(ARG "" "TARGET" "SOURCES;DEPENDS" ${ARGN})
  set(out_dir ${CMAKE_CURRENT_BINARY_DIR}/spv/linktrack/spv)
  file(MAKE_DIRECTORY ${out_dir})
  set(headers)
  foreach(src ${ARG_SOURCES})
    get_filename_component(stem ${src} NAME_WE)
    # snake_case file name -> CamelCase variable: engine_score -> kEngineScoreSpv
    string(REPLACE "_" ";" parts ${stem})
    set(camel "")
    foreach(p ${parts})
      string(SUBSTRING ${p} 0 1 first)
      string(TOUPPER ${first} first)
      string(SUBSTRING ${p} 1 -1 rest)
      string(APPEND camel "${first}${rest}")
    endforeach()
    set(header ${out_dir}/${stem}.spv.h)
    add_custom_command(
      OUTPUT ${header}
      COMMAND ${GLSLANG_VALIDATOR} -V --target-env vulkan1.2 -Os
              -I${CMAKE_CURRENT_SOURCE_DIR}/common
              --vn k${camel}Spv -o ${header} ${CMAKE_CURRENT_SOURCE_DIR}/${src}
      DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${src} ${ARG_DEPENDS}
      COMMENT "glslang: ${src} -> SPIR-V"
      VERBATIM)
    list(APPEND headers ${header})
  endforeach()
  add_custom_target(${ARG_TARGET}_spv DEPENDS ${headers})
  add_library(${ARG_TARGET} INTERFACE)
  add_dependencies(${ARG_TARGET} ${ARG_TARGET}_spv)
  target_include_directories(${ARG_TARGET} INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/spv>)
endfunction()
