# predictor: lane graph types, lane association, road graph, k-means, intention
# points, models. No SUMO, no DDS.
add_library(predictor
  agent_class.cpp
  atomic_file.cpp
  content_hash.cpp
  vclass.cpp
  baselines.cpp
  intent_generator.cpp
  kmeans.cpp
  lane_graph.cpp
  road_graph.cpp
  static_intents.cpp
  model/mtr_config.cpp
  model/scene_inputs.cpp
  model/mtr_net.cpp
  model/mtr_model.cpp
  model/mtr_train.cpp
)
# The k-means and Dijkstra loops are the per-agent hot path: let them vectorise.
set_source_files_properties(kmeans.cpp road_graph.cpp PROPERTIES COMPILE_OPTIONS -O3)
target_include_directories(predictor PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(predictor PUBLIC Eigen3::Eigen PRIVATE nanoflann::nanoflann nlohmann_json::nlohmann_json yaml-cpp intentloop_warnings)
# The torch translation units: the only ones that see its headers (about 18 s each).
target_link_libraries(predictor PRIVATE torch)
set_source_files_properties(model/mtr_net.cpp model/mtr_model.cpp model/mtr_train.cpp PROPERTIES COMPILE_OPTIONS "-Wno-conversion;-Wno-shadow;-Wno-old-style-cast")
