# predictor: lane graph, lane association and road graph (map/), k-means and
# intention points (intents/), baselines, and the MTR-style model (model/).
# No SUMO, no DDS.
#
# A shared library, so that the model's torch half (libintentloop_mtr.so,
# loaded on first use: model/mtr_plugin.hpp) and the programs share one copy.
add_library(predictor SHARED
  agent_class.cpp
  baselines.cpp
  plugin_library.cpp
  map/vclass.cpp
  map/lane_graph.cpp
  map/road_graph.cpp
  map/lane_graph_summary.cpp
  intents/intent_generator.cpp
  intents/kmeans.cpp
  intents/static_intents.cpp
  adaptive/adaptive.cpp
  model/mtr_config.cpp
  model/scene_inputs.cpp
  model/mtr_loader.cpp
  python/python_loader.cpp
)
set_target_properties(predictor PROPERTIES OUTPUT_NAME intentloop_predictor)
# The k-means and Dijkstra loops are the per-agent hot path: let them vectorise.
set_source_files_properties(intents/kmeans.cpp map/road_graph.cpp PROPERTIES COMPILE_OPTIONS -O3)
target_include_directories(predictor PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(predictor PUBLIC common Eigen3::Eigen nlohmann_json::nlohmann_json PRIVATE nanoflann::nanoflann yaml-cpp ${CMAKE_DL_LIBS} intentloop_warnings)

# The model's torch half: the only translation units that see torch's headers
# (about 18 s each), and the only library that links it.
add_library(intentloop_mtr SHARED
  model/mtr_net.cpp
  model/mtr_model.cpp
  model/mtr_train.cpp
)
target_link_libraries(intentloop_mtr PUBLIC predictor PRIVATE torch nlohmann_json::nlohmann_json yaml-cpp intentloop_warnings)
set_source_files_properties(model/mtr_net.cpp model/mtr_model.cpp model/mtr_train.cpp PROPERTIES COMPILE_OPTIONS "-Wno-conversion;-Wno-shadow;-Wno-old-style-cast")

# Python predictors' half with libpython: the embedded interpreter and the
# numpy conversions (python/python_plugin.hpp), loaded on first use.
add_library(intentloop_python SHARED
  python/python_predictor.cpp
  python/scene_arrays.cpp
)
target_link_libraries(intentloop_python PUBLIC predictor PRIVATE pybind11::embed intentloop_warnings)
set_source_files_properties(python/python_predictor.cpp python/scene_arrays.cpp PROPERTIES COMPILE_OPTIONS "-Wno-shadow;-Wno-old-style-cast;-Wno-conversion")
