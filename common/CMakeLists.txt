# common: utilities every layer uses (atomic writes, content hashes, YAML
# fields, threads, progress bars, the time base). It includes no other layer.
# Shared, as predictor is (predictor/CMakeLists.txt).
add_library(common SHARED
  atomic_file.cpp
  box.cpp
  content_hash.cpp
  progress.cpp
  read_file.cpp
)
set_target_properties(common PROPERTIES OUTPUT_NAME intentloop_common)
target_include_directories(common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(common PUBLIC yaml-cpp Eigen3::Eigen PRIVATE intentloop_warnings)
