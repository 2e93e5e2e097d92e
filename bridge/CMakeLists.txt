# bridge: SUMO net -> lane graph, SUMO sessions and sampling, DDS, scoring.
find_package(CycloneDDS REQUIRED)
idlc_generate(TARGET intentloop_messages FILES dds/wire.idl WARNINGS no-implicit-extensibility)

# The loopback-only Cyclone configuration every participant uses by default:
# one file in the tree (for users' CYCLONEDDS_URI too), compiled in.
file(READ dds/loopback.xml INTENTLOOP_LOOPBACK_XML)
string(STRIP "${INTENTLOOP_LOOPBACK_XML}" INTENTLOOP_LOOPBACK_XML)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS dds/loopback.xml)
configure_file(dds/loopback_config.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/loopback_config.hpp @ONLY)

# WOMD's Scenario (bridge/womd/womd.proto: our interface with WOMD's names and
# field numbers), compiled by protoc; its generated code is not ours to warn about.
find_package(Protobuf REQUIRED)
protobuf_generate_cpp(WOMD_PROTO_SOURCES WOMD_PROTO_HEADERS womd/womd.proto)
add_library(womd_proto STATIC ${WOMD_PROTO_SOURCES})
target_include_directories(womd_proto SYSTEM PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(womd_proto PUBLIC protobuf::libprotobuf)

add_library(bridge
  sumo/sumo_net.cpp
  sumo/xml_scanner.cpp
  sumo/process.cpp
  sumo/sumo_session.cpp
  sumo/libsumo_session.cpp
  sumo/libtraci_session.cpp
  data/dataset.cpp
  data/state_tracks.cpp
  data/sample_cutter.cpp
  data/violation_label.cpp
  metrics/calibration.cpp
  metrics/motion_metrics.cpp
  metrics/scoring.cpp
  dds/endpoint.cpp
  dds/messages.cpp
  dds/predictor_node.cpp
  dds/security.cpp
)
target_include_directories(bridge PUBLIC ${PROJECT_SOURCE_DIR})
# idlc writes wire.h and wire.c into the build folder (C: the project enables it).
# wire.c compiles into bridge only; its header (in the build folder) is public.
target_include_directories(bridge PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(bridge PUBLIC predictor CycloneDDS::ddsc PRIVATE intentloop_messages pugixml::pugixml hdf5::hdf5 SUMO::libsumocpp SUMO::libtracicpp intentloop_warnings)
# SUMO's headers are not warning-clean under our flags.
set_source_files_properties(sumo/libsumo_session.cpp sumo/libtraci_session.cpp PROPERTIES COMPILE_OPTIONS "-Wno-old-style-cast;-Wno-shadow;-Wno-conversion;-Wno-pedantic;-Wno-overloaded-virtual")

# The worked example of bridge/dds/DDS.md: a predictor in plain C that knows
# only wire.idl (tests/sim/eval/run_test.cpp runs it against `intentloop run`).
add_executable(cv_predictor_example dds/example/cv_predictor.c)
target_link_libraries(cv_predictor_example PRIVATE intentloop_messages CycloneDDS::ddsc m)

# The importable Python module `intentloop` (predictor/python/PYTHON.md):
# build/python/intentloop*.so, for PYTHONPATH=build/python. The dataset
# reader's sources are compiled into it (bridge itself is a static archive
# built without -fPIC).
pybind11_add_module(intentloop_module MODULE
  python/module.cpp
  ${PROJECT_SOURCE_DIR}/predictor/python/scene_arrays.cpp
  sumo/sumo_net.cpp
  sumo/xml_scanner.cpp
  data/dataset.cpp
  data/state_tracks.cpp
  data/violation_label.cpp
)
set_target_properties(intentloop_module PROPERTIES
  OUTPUT_NAME intentloop
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python
  BUILD_RPATH_USE_ORIGIN ON
  BUILD_RPATH "$ORIGIN/../lib")
target_include_directories(intentloop_module PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(intentloop_module PRIVATE predictor hdf5::hdf5 pugixml::pugixml intentloop_warnings)
target_compile_definitions(intentloop_module PRIVATE INTENTLOOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_source_files_properties(python/module.cpp ${PROJECT_SOURCE_DIR}/predictor/python/scene_arrays.cpp
  PROPERTIES COMPILE_OPTIONS "-Wno-shadow;-Wno-old-style-cast;-Wno-conversion")

# WOMD in and out (bridge/womd/WOMD.md), apart from bridge: the CLI's front
# links bridge and must not load libprotobuf to print --help.
add_library(bridge_womd STATIC womd/tfrecord.cpp womd/womd_export.cpp womd/womd_import.cpp womd/womd_predictions.cpp)
target_link_libraries(bridge_womd PUBLIC bridge PRIVATE womd_proto nlohmann_json::nlohmann_json intentloop_warnings)
