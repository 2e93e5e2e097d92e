#pragma once
// No U-turns on the spot for a shipped net's drivers (scenario key
// `turnarounds: false`; the default keeps them).
//
// netconvert gives most junctions of an OpenStreetMap net a turnaround: a
// connection from an edge straight back onto its reverse edge, a half circle
// of a lane's width. SUMO drives a 5 m car round it as if it turned on the
// spot; the body we report (bridge/sumo/body_follower.hpp), like a real car's
// (a turning circle of about 10 m), sweeps across the opposite lane and the
// lane it came from, through the cars that follow it there. On Berlin these
// U-turns were most of SUMO's own collisions at speed; but without them its
// drivers loop round blocks instead, and Berlin jams (results/README.md,
// "Smoothness"), so the default keeps them. netconvert's
// --no-turnarounds only acts when it computes connections, not on a net it
// loads, so the turnarounds are deleted by name, in a connection file. Dead
// ends keep theirs: there a U-turn is the only way on.

#include <cstddef>
#include <filesystem>

namespace intentloop {

/// Writes `out`: a netconvert connection file (`<delete from= to=/>`) that
/// removes every turnaround of the SUMO net `in` (connections with dir="t")
/// whose junction has another way out. Throws std::runtime_error naming the
/// file on a net that does not parse. Returns how many edge pairs it deletes.
std::size_t write_turnaround_deletions(const std::filesystem::path& in, const std::filesystem::path& out);

}  // namespace intentloop
