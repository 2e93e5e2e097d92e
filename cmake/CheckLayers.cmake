# Dependencies point one way: common <- predictor <- bridge <- sim. Fails the
# build, naming the file and the include, when a layer includes one above it.
# Run by the check_layers target (top-level CMakeLists.txt) on every build.
set(_forbidden_common "predictor/|bridge/|sim/")
set(_forbidden_predictor "bridge/|sim/")
set(_forbidden_bridge "sim/")
set(_violations "")
foreach(_layer common predictor bridge)
  file(GLOB_RECURSE _files "${SOURCE_DIR}/${_layer}/*.hpp" "${SOURCE_DIR}/${_layer}/*.cpp"
       "${SOURCE_DIR}/${_layer}/*.inc" "${SOURCE_DIR}/${_layer}/*.c")
  foreach(_file IN LISTS _files)
    file(STRINGS "${_file}" _includes REGEX "^[ \t]*#[ \t]*include[ \t]*\"(${_forbidden_${_layer}})")
    foreach(_line IN LISTS _includes)
      file(RELATIVE_PATH _rel "${SOURCE_DIR}" "${_file}")
      string(STRIP "${_line}" _line)
      string(APPEND _violations "\n  ${_rel}: ${_line} (${_layer}/ may not include ${_forbidden_${_layer}})")
    endforeach()
  endforeach()
endforeach()
if(_violations)
  message(FATAL_ERROR "layering: an include points up (common <- predictor <- bridge <- sim):${_violations}")
endif()
