# predictor: lane graph types, lane association, road graph, k-means, intention
# points, models. No SUMO, no DDS.
add_library(predictor
  agent_class.cpp
  atomic_file.cpp
  lane_graph.cpp
)
target_include_directories(predictor PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(predictor PUBLIC Eigen3::Eigen PRIVATE nanoflann::nanoflann intentloop_warnings)
