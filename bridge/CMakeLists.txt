# bridge: SUMO net -> lane graph, SUMO sessions and sampling, DDS, scoring.
add_library(bridge
  process.cpp
  sumo_net.cpp
)
target_include_directories(bridge PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(bridge PUBLIC predictor PRIVATE pugixml::pugixml intentloop_warnings)
