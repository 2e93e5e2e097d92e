#include "bridge/dataset.hpp"

#include <hdf5.h>

#include "bridge/hdf5_util.hpp"
#include "bridge/state_tracks.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <utility>

#include "predictor/atomic_file.hpp"
#include "predictor/content_hash.hpp"

namespace intentloop {
namespace {

using namespace hdf5;

constexpr const char* kFormat = "intentloop-dataset";

// SUMO's tools open a net with a comment naming the date and the output path;
// embedded and hashed without it, a recording does not depend on when or where
// its net was compiled.
std::string without_generator_comment(std::string net) {
  const std::size_t open = net.find("<!-- generated on ");
  const std::size_t first_element = net.find("<net");
  if (open == std::string::npos || open > first_element) return net;
  std::size_t close = net.find("-->", open);
  if (close == std::string::npos) return net;
  close += 3;
  while (close < net.size() && (net[close] == '\n' || net[close] == '\r')) ++close;
  net.erase(open, close - open);
  return net;
}
}  // namespace

namespace {

// /signal_links, /signal_times and /signal_states (bridge/DATASET.md).
void write_signals(hid_t root, hid_t gcpl, hid_t str, const std::vector<std::pair<std::uint16_t, DatasetSignals>>& all) {
  std::vector<std::uint16_t> l_runs, t_runs;
  std::vector<std::string> from, to, tls;
  std::vector<std::int32_t> indices;
  std::vector<double> times;
  std::vector<std::uint64_t> begins;
  std::vector<std::uint32_t> counts;
  std::vector<std::uint8_t> states;
  for (const auto& [run, s] : all) {
    for (const auto& l : s.links) {
      l_runs.push_back(run);
      from.push_back(l.from_lane);
      to.push_back(l.to_lane);
      tls.push_back(l.traffic_light);
      indices.push_back(l.link_index);
    }
    for (std::size_t t = 0; t < s.times_s.size(); ++t) {
      t_runs.push_back(run);
      times.push_back(s.times_s[t]);
      begins.push_back(states.size());
      counts.push_back(static_cast<std::uint32_t>(s.links.size()));
      for (std::size_t i = 0; i < s.links.size(); ++i) states.push_back(static_cast<std::uint8_t>(s.states[t * s.links.size() + i]));
    }
  }
  Handle links(H5Gcreate2(root, "signal_links", H5P_DEFAULT, gcpl, H5P_DEFAULT), H5Gclose, "create /signal_links");
  const auto nl = static_cast<hsize_t>(l_runs.size());
  const auto fp = c_strings(from), tp = c_strings(to), lp = c_strings(tls);
  Column(links.get(), "run", H5T_NATIVE_UINT16, {}, true).append(l_runs.data(), nl);
  Column(links.get(), "from_lane", str, {}, false).append(fp.data(), nl);
  Column(links.get(), "to_lane", str, {}, false).append(tp.data(), nl);
  Column(links.get(), "traffic_light", str, {}, false).append(lp.data(), nl);
  Column(links.get(), "link_index", H5T_NATIVE_INT32, {}, true).append(indices.data(), nl);
  links.reset();
  Handle when(H5Gcreate2(root, "signal_times", H5P_DEFAULT, gcpl, H5P_DEFAULT), H5Gclose, "create /signal_times");
  const auto nt = static_cast<hsize_t>(t_runs.size());
  Column(when.get(), "run", H5T_NATIVE_UINT16, {}, true).append(t_runs.data(), nt);
  Column(when.get(), "time_s", H5T_NATIVE_DOUBLE, {}, true).append(times.data(), nt);
  Column(when.get(), "state_begin", H5T_NATIVE_UINT64, {}, true).append(begins.data(), nt);
  Column(when.get(), "state_count", H5T_NATIVE_UINT32, {}, true).append(counts.data(), nt);
  when.reset();
  Column(root, "signal_states", H5T_NATIVE_UINT8, {}, true).append(states.data(), static_cast<hsize_t>(states.size()));
}

}  // namespace

struct DatasetWriter::Impl {
  std::filesystem::path destination, temp;
  DatasetMeta meta;
  Handle file, samples, neighbours, str;
  Column agent_id, agent_class, vclass, a_vclass, time_s, run, lane_id, agent_row,
      neighbour_begin, neighbour_count, violation, violation_phase, violation_start_s, deviation_m, sumo_contact;
  Column a_agent_id, a_class, a_run, a_time_s, a_step, a_track, neighbour_rows, states, state_valid;
  // /tracks, one entry per track started; filled in when the track is closed.
  struct TrackRow {
    std::uint16_t run = 0;
    std::string agent_id;
    std::int64_t first_step = 0;
    std::uint64_t state_begin = 0;
    std::uint32_t state_count = 0;
  };
  std::vector<TrackRow> tracks;
  StateTrackBuilder builder;
  int open_run = -1;  // the run whose tracks the builder holds
  std::uint64_t states_written = 0;

  void write_tracks(std::vector<StateTrack> closed);
  void write_track_table(hid_t root, hid_t gcpl);
  std::vector<DatasetRun> runs;
  std::vector<DatasetEvent> events;
  std::vector<std::uint16_t> event_runs;
  std::vector<DatasetViolation> violations;
  std::vector<std::uint16_t> violation_runs;
  std::vector<std::pair<std::uint16_t, DatasetSignals>> signals;
  std::map<std::string, std::string> nets;  // content hash -> net file bytes
  std::size_t written = 0, agents_written = 0, refs_written = 0;
  bool committed = false;
};

DatasetWriter::DatasetWriter(std::filesystem::path destination, DatasetMeta meta) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.destination = std::move(destination);
  if (m.destination.has_parent_path()) std::filesystem::create_directories(m.destination.parent_path());
  m.temp = temporary_sibling(m.destination);
  m.meta = meta;
  Handle fcpl(H5Pcreate(H5P_FILE_CREATE), H5Pclose, "create file properties");
  check(H5Pset_obj_track_times(fcpl.get(), false), "turn off root times");
  m.file = Handle(H5Fcreate(m.temp.c_str(), H5F_ACC_TRUNC, fcpl.get(), H5P_DEFAULT), H5Fclose, "create " + m.temp.string());
  const Handle gcpl = group_props();
  m.samples = Handle(H5Gcreate2(m.file.get(), "samples", H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), H5Gclose, "create /samples");
  m.neighbours = Handle(H5Gcreate2(m.file.get(), "agents", H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), H5Gclose,
                        "create /agents");
  m.str = string_type();
  const hid_t s = m.samples.get(), n = m.neighbours.get();
  const hsize_t k = kStateFields;
  m.agent_id = Column(s, "agent_id", m.str.get(), {}, false);
  m.agent_class = Column(s, "class", H5T_NATIVE_UINT8, {}, true);
  m.vclass = Column(s, "vclass", m.str.get(), {}, false);
  m.time_s = Column(s, "time_s", H5T_NATIVE_DOUBLE, {}, true);
  m.run = Column(s, "run", H5T_NATIVE_UINT16, {}, true);
  m.lane_id = Column(s, "lane_id", m.str.get(), {}, false);
  m.agent_row = Column(s, "agent_row", H5T_NATIVE_UINT64, {}, true);
  m.neighbour_begin = Column(s, "neighbour_begin", H5T_NATIVE_UINT64, {}, true);
  m.neighbour_count = Column(s, "neighbour_count", H5T_NATIVE_UINT32, {}, true);
  m.violation = Column(s, "violation", H5T_NATIVE_UINT8, {}, true);
  m.violation_phase = Column(s, "violation_phase", H5T_NATIVE_UINT8, {}, true);
  m.violation_start_s = Column(s, "violation_start_s", H5T_NATIVE_DOUBLE, {}, true);
  m.deviation_m = Column(s, "deviation_m", H5T_NATIVE_FLOAT, {}, true);
  m.sumo_contact = Column(s, "sumo_contact", H5T_NATIVE_UINT8, {}, true);
  m.a_agent_id = Column(n, "agent_id", m.str.get(), {}, false);
  m.a_class = Column(n, "class", H5T_NATIVE_UINT8, {}, true);
  m.a_vclass = Column(n, "vclass", m.str.get(), {}, false);
  m.a_run = Column(n, "run", H5T_NATIVE_UINT16, {}, true);
  m.a_time_s = Column(n, "time_s", H5T_NATIVE_DOUBLE, {}, true);
  m.a_step = Column(n, "step", H5T_NATIVE_INT64, {}, true);
  m.a_track = Column(n, "track", H5T_NATIVE_UINT64, {}, true);
  m.neighbour_rows = Column(m.file.get(), "neighbour_rows", H5T_NATIVE_UINT64, {}, true);
  m.states = Column(m.file.get(), "states", H5T_NATIVE_FLOAT, {k}, true, kStateChunkRows);
  m.state_valid = Column(m.file.get(), "state_valid", H5T_NATIVE_UINT8, {}, true, kStateChunkRows);
}

DatasetWriter::~DatasetWriter() {
  if (impl_->committed) return;
  const auto temp = impl_->temp;
  impl_.reset();  // closes every handle before the file is removed
  std::error_code ignored;
  std::filesystem::remove(temp, ignored);
}

std::uint16_t DatasetWriter::add_run(const DatasetRun& run) {
  if (impl_->runs.size() >= 65535) throw std::runtime_error("a dataset holds at most 65535 runs");
  return add_run(run, read_file_bytes(run.net_file));
}

std::uint16_t DatasetWriter::add_run(const DatasetRun& run, std::string bytes) {
  if (impl_->runs.size() >= 65535) throw std::runtime_error("a dataset holds at most 65535 runs");
  DatasetRun r = run;
  bytes = without_generator_comment(std::move(bytes));
  r.net_hash = content_hash(bytes);
  impl_->nets.try_emplace(r.net_hash, std::move(bytes));
  impl_->runs.push_back(std::move(r));
  return static_cast<std::uint16_t>(impl_->runs.size() - 1);
}

std::size_t DatasetWriter::samples_written() const { return impl_->written; }

void DatasetWriter::add_events(const std::vector<DatasetEvent>& events, std::uint16_t run) {
  impl_->events.insert(impl_->events.end(), events.begin(), events.end());
  impl_->event_runs.insert(impl_->event_runs.end(), events.size(), run);
}

void DatasetWriter::add_signals(const DatasetSignals& signals, std::uint16_t run) {
  if (signals.states.size() != signals.times_s.size() * signals.links.size()) {
    throw std::invalid_argument("signal states of run " + std::to_string(run) + ": " + std::to_string(signals.states.size()) +
                                " states for " + std::to_string(signals.times_s.size()) + " times x " +
                                std::to_string(signals.links.size()) + " links");
  }
  impl_->signals.push_back({run, signals});
}

void DatasetWriter::add_violations(const std::vector<DatasetViolation>& violations, std::uint16_t run) {
  impl_->violations.insert(impl_->violations.end(), violations.begin(), violations.end());
  impl_->violation_runs.insert(impl_->violation_runs.end(), violations.size(), run);
}

void DatasetWriter::write(const std::vector<Sample>& batch, std::uint16_t run) {
  Impl& m = *impl_;
  const auto n = static_cast<hsize_t>(batch.size());
  if (n == 0) return;
  if (m.open_run != run) {
    m.write_tracks(m.builder.close_all());
    m.open_run = run;
  }
  // Agents are stored once per (run, time) in /agents; a sample names its
  // neighbours by row there, so their states are not repeated per sample. A
  // row's states are a window of its agent's track in /states.
  std::map<std::pair<double, std::string>, std::uint64_t> agent_row;
  std::vector<std::string> a_ids, a_vclasses;
  std::vector<std::uint8_t> a_classes;
  std::vector<double> a_times;
  std::vector<std::int64_t> a_steps;
  std::vector<std::uint64_t> a_tracks;
  auto row_of = [&](double time_s, const std::string& id, AgentClass c, const std::string& vclass, const Track& track,
                    const std::array<StateRow, kFutureSteps>& future, const std::array<std::uint8_t, kFutureSteps>& future_valid) {
    auto [it, fresh] = agent_row.try_emplace({time_s, id}, m.agents_written + a_ids.size());
    if (fresh) {
      const std::int64_t step = std::llround(time_s / m.meta.step_length_s);
      a_ids.push_back(id);
      a_classes.push_back(static_cast<std::uint8_t>(c));
      a_vclasses.push_back(vclass);
      a_times.push_back(time_s);
      a_steps.push_back(step);
      a_tracks.push_back(m.builder.add(id, step, window_of(track, future, future_valid)));
    }
    return it->second;
  };
  std::vector<std::string> ids, lanes, vclasses;
  std::vector<std::uint8_t> classes;
  std::vector<double> times;
  std::vector<std::uint16_t> runs(batch.size(), run);
  std::vector<std::uint64_t> rows, begins, refs;
  std::vector<std::uint32_t> counts;
  std::vector<std::uint8_t> violations, phases, contacts;
  std::vector<double> violation_starts;
  std::vector<float> deviations;
  for (const Sample& s : batch) {
    violations.push_back(static_cast<std::uint8_t>(s.violation));
    phases.push_back(static_cast<std::uint8_t>(s.violation_phase));
    violation_starts.push_back(s.violation_start_s);
    deviations.push_back(static_cast<float>(s.deviation_m));
    contacts.push_back(s.sumo_contact ? 1 : 0);
    ids.push_back(s.agent_id);
    lanes.push_back(s.lane_id);
    classes.push_back(static_cast<std::uint8_t>(s.agent_class));
    times.push_back(s.time_s);
    rows.push_back(row_of(s.time_s, s.agent_id, s.agent_class, s.vclass, s.track, s.future, s.future_valid));
    vclasses.push_back(s.vclass);
    begins.push_back(m.refs_written + refs.size());
    counts.push_back(static_cast<std::uint32_t>(s.neighbours.size()));
    for (const NeighbourTrack& nb : s.neighbours) {
      refs.push_back(row_of(s.time_s, nb.id, nb.agent_class, nb.vclass, nb.track(), nb.future().states, nb.future().valid));
    }
  }
  static_assert(sizeof(StateRow) == kStateFields * sizeof(float), "StateRow must be packed floats");
  const auto id_ptrs = c_strings(ids), lane_ptrs = c_strings(lanes), a_id_ptrs = c_strings(a_ids);
  const auto vclass_ptrs = c_strings(vclasses), a_vclass_ptrs = c_strings(a_vclasses);
  m.agent_id.append(id_ptrs.data(), n);
  m.agent_class.append(classes.data(), n);
  m.vclass.append(vclass_ptrs.data(), n);
  m.time_s.append(times.data(), n);
  m.run.append(runs.data(), n);
  m.lane_id.append(lane_ptrs.data(), n);
  m.agent_row.append(rows.data(), n);
  m.neighbour_begin.append(begins.data(), n);
  m.neighbour_count.append(counts.data(), n);
  m.violation.append(violations.data(), n);
  m.violation_phase.append(phases.data(), n);
  m.violation_start_s.append(violation_starts.data(), n);
  m.deviation_m.append(deviations.data(), n);
  m.sumo_contact.append(contacts.data(), n);
  const auto na = static_cast<hsize_t>(a_ids.size());
  m.a_agent_id.append(a_id_ptrs.data(), na);
  m.a_class.append(a_classes.data(), na);
  m.a_vclass.append(a_vclass_ptrs.data(), na);
  const std::vector<std::uint16_t> a_runs(a_ids.size(), run);
  m.a_run.append(a_runs.data(), na);
  m.a_time_s.append(a_times.data(), na);
  m.a_step.append(a_steps.data(), na);
  m.a_track.append(a_tracks.data(), na);
  m.neighbour_rows.append(refs.data(), static_cast<hsize_t>(refs.size()));
  m.written += batch.size();
  m.agents_written += a_ids.size();
  m.refs_written += refs.size();
  m.write_tracks(m.builder.close_before(std::llround(batch.back().time_s / m.meta.step_length_s)));
}

// Appends closed tracks' states to /states and fills in their /tracks rows.
void DatasetWriter::Impl::write_tracks(std::vector<StateTrack> closed) {
  std::vector<StateRow> rows;
  std::vector<std::uint8_t> flags;
  tracks.resize(builder.started());
  for (StateTrack& t : closed) {
    tracks[t.index] = {static_cast<std::uint16_t>(open_run), std::move(t.agent_id), t.first_step, states_written + rows.size(),
                       static_cast<std::uint32_t>(t.states.size())};
    rows.insert(rows.end(), t.states.begin(), t.states.end());
    flags.insert(flags.end(), t.valid.begin(), t.valid.end());
  }
  states.append(rows.data(), static_cast<hsize_t>(rows.size()));
  state_valid.append(flags.data(), static_cast<hsize_t>(flags.size()));
  states_written += rows.size();
}

// /tracks: every track's run, agent, first step and slice of /states.
void DatasetWriter::Impl::write_track_table(hid_t root, hid_t gcpl) {
  Handle group(H5Gcreate2(root, "tracks", H5P_DEFAULT, gcpl, H5P_DEFAULT), H5Gclose, "create /tracks");
  std::vector<std::uint16_t> track_runs;
  std::vector<std::string> ids;
  std::vector<std::int64_t> firsts;
  std::vector<std::uint64_t> begins;
  std::vector<std::uint32_t> counts;
  for (const TrackRow& t : tracks) {
    track_runs.push_back(t.run);
    ids.push_back(t.agent_id);
    firsts.push_back(t.first_step);
    begins.push_back(t.state_begin);
    counts.push_back(t.state_count);
  }
  const auto n = static_cast<hsize_t>(tracks.size());
  const auto id_ptrs = c_strings(ids);
  Column(group.get(), "run", H5T_NATIVE_UINT16, {}, true).append(track_runs.data(), n);
  Column(group.get(), "agent_id", str.get(), {}, false).append(id_ptrs.data(), n);
  Column(group.get(), "first_step", H5T_NATIVE_INT64, {}, true).append(firsts.data(), n);
  Column(group.get(), "state_begin", H5T_NATIVE_UINT64, {}, true).append(begins.data(), n);
  Column(group.get(), "state_count", H5T_NATIVE_UINT32, {}, true).append(counts.data(), n);
}

void DatasetWriter::commit() {
  Impl& m = *impl_;
  const hid_t root = m.file.get();
  write_string_attribute(root, "format", kFormat);
  const int version = kDatasetSchemaVersion;
  write_attribute(root, "schema_version", H5T_NATIVE_INT, &version);
  write_attribute(root, "step_length_s", H5T_NATIVE_DOUBLE, &m.meta.step_length_s);
  write_attribute(root, "sample_every_s", H5T_NATIVE_DOUBLE, &m.meta.sample_every_s);
  write_attribute(root, "neighbour_radius_m", H5T_NATIVE_DOUBLE, &m.meta.neighbour_radius_m);
  const int hist = kHistorySteps, fut = kFutureSteps;
  write_attribute(root, "history_steps", H5T_NATIVE_INT, &hist);
  write_attribute(root, "future_steps", H5T_NATIVE_INT, &fut);
  std::string fields;
  for (const char* f : kStateFieldNames) fields += (fields.empty() ? "" : ",") + std::string(f);
  write_string_attribute(root, "state_fields", fields);
  write_string_attribute(root, "classes", "0=vehicle,1=cyclist,2=pedestrian");

  const Handle gcpl = group_props();
  m.write_tracks(m.builder.close_all());
  m.write_track_table(root, gcpl.get());
  Handle runs(H5Gcreate2(root, "runs", H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), H5Gclose, "create /runs");
  std::vector<std::string> names, hashes, nets, files, net_hashes;
  std::vector<std::uint64_t> seeds;
  for (const DatasetRun& r : m.runs) {
    names.push_back(r.scenario);
    hashes.push_back(r.scenario_hash);
    nets.push_back(r.net_file);
    files.push_back(r.scenario_file);
    seeds.push_back(r.seed);
    net_hashes.push_back(r.net_hash);
  }
  const auto rows = static_cast<hsize_t>(m.runs.size());
  const auto a = c_strings(names), b = c_strings(hashes), c = c_strings(nets), d = c_strings(files), nh = c_strings(net_hashes);
  Column(runs.get(), "scenario", m.str.get(), {}, false).append(a.data(), rows);
  Column(runs.get(), "scenario_hash", m.str.get(), {}, false).append(b.data(), rows);
  Column(runs.get(), "net_file", m.str.get(), {}, false).append(c.data(), rows);
  Column(runs.get(), "scenario_file", m.str.get(), {}, false).append(d.data(), rows);
  Column(runs.get(), "seed", H5T_NATIVE_UINT64, {}, true).append(seeds.data(), rows);
  Column(runs.get(), "net_hash", m.str.get(), {}, false).append(nh.data(), rows);
  runs.reset();
  Handle nets_group(H5Gcreate2(root, "nets", H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), H5Gclose, "create /nets");
  for (const auto& [hash, bytes] : m.nets) write_blob(nets_group.get(), hash, bytes);  // std::map: in hash order
  nets_group.reset();

  Handle events(H5Gcreate2(root, "events", H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), H5Gclose, "create /events");
  std::vector<double> event_times;
  std::vector<std::string> event_types, event_agents, event_others, event_causes;
  for (const DatasetEvent& e : m.events) {
    event_times.push_back(e.time_s);
    event_types.push_back(e.type);
    event_agents.push_back(e.agent);
    event_others.push_back(e.other);
    event_causes.push_back(e.cause);
  }
  const auto event_rows = static_cast<hsize_t>(m.events.size());
  const auto et = c_strings(event_types), ea = c_strings(event_agents), eo = c_strings(event_others), ec = c_strings(event_causes);
  Column(events.get(), "time_s", H5T_NATIVE_DOUBLE, {}, true).append(event_times.data(), event_rows);
  Column(events.get(), "run", H5T_NATIVE_UINT16, {}, true).append(m.event_runs.data(), event_rows);
  Column(events.get(), "type", m.str.get(), {}, false).append(et.data(), event_rows);
  Column(events.get(), "agent", m.str.get(), {}, false).append(ea.data(), event_rows);
  Column(events.get(), "other", m.str.get(), {}, false).append(eo.data(), event_rows);
  Column(events.get(), "cause", m.str.get(), {}, false).append(ec.data(), event_rows);
  events.reset();

  Handle violations(H5Gcreate2(root, "violations", H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), H5Gclose, "create /violations");
  std::vector<std::string> v_agents, v_types, v_details;
  std::vector<double> v_starts, v_ends;
  for (const DatasetViolation& v : m.violations) {
    v_agents.push_back(v.agent);
    v_types.emplace_back(to_string(v.type));
    v_details.push_back(v.detail);
    v_starts.push_back(v.start_s);
    v_ends.push_back(v.end_s);
  }
  const auto v_rows = static_cast<hsize_t>(m.violations.size());
  const auto va = c_strings(v_agents), vt = c_strings(v_types), vd = c_strings(v_details);
  Column(violations.get(), "run", H5T_NATIVE_UINT16, {}, true).append(m.violation_runs.data(), v_rows);
  Column(violations.get(), "agent", m.str.get(), {}, false).append(va.data(), v_rows);
  Column(violations.get(), "type", m.str.get(), {}, false).append(vt.data(), v_rows);
  Column(violations.get(), "start_s", H5T_NATIVE_DOUBLE, {}, true).append(v_starts.data(), v_rows);
  Column(violations.get(), "end_s", H5T_NATIVE_DOUBLE, {}, true).append(v_ends.data(), v_rows);
  Column(violations.get(), "detail", m.str.get(), {}, false).append(vd.data(), v_rows);
  violations.reset();

  Handle phases(H5Gcreate2(root, "violation_phases", H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), H5Gclose,
                "create /violation_phases");
  std::vector<std::uint64_t> p_rows;
  std::vector<std::string> p_names;
  std::vector<double> p_starts, p_ends;
  for (std::size_t i = 0; i < m.violations.size(); ++i) {
    for (const PhaseSpan& p : m.violations[i].phases) {
      p_rows.push_back(i);
      p_names.emplace_back(to_string(p.phase));
      p_starts.push_back(p.start_s);
      p_ends.push_back(p.end_s);
    }
  }
  const auto ph_rows = static_cast<hsize_t>(p_rows.size());
  const auto pn = c_strings(p_names);
  Column(phases.get(), "violation", H5T_NATIVE_UINT64, {}, true).append(p_rows.data(), ph_rows);
  Column(phases.get(), "phase", m.str.get(), {}, false).append(pn.data(), ph_rows);
  Column(phases.get(), "start_s", H5T_NATIVE_DOUBLE, {}, true).append(p_starts.data(), ph_rows);
  Column(phases.get(), "end_s", H5T_NATIVE_DOUBLE, {}, true).append(p_ends.data(), ph_rows);
  phases.reset();
  write_signals(root, gcpl.get(), m.str.get(), m.signals);

  // Close everything, then move the finished file into place.
  const auto temp = m.temp, destination = m.destination;
  for (Column* column : {&m.agent_id, &m.agent_class, &m.vclass, &m.a_vclass, &m.time_s, &m.run, &m.lane_id, &m.agent_row,
                    &m.neighbour_begin, &m.neighbour_count, &m.violation, &m.violation_phase,
                    &m.violation_start_s, &m.deviation_m, &m.sumo_contact, &m.a_agent_id, &m.a_class, &m.a_run, &m.a_time_s,
                    &m.a_step, &m.a_track, &m.neighbour_rows, &m.states, &m.state_valid}) {
    *column = Column();
  }
  m.samples.reset();
  m.neighbours.reset();
  m.str.reset();
  check(H5Fflush(m.file.get(), H5F_SCOPE_GLOBAL), "flush " + temp.string());
  m.file.reset();
  std::filesystem::rename(temp, destination);
  m.committed = true;
}

namespace {

using namespace hdf5;

class Reader {
 public:
  explicit Reader(const std::filesystem::path& path) : path_(path.string()) {
    if (!std::filesystem::exists(path)) throw std::runtime_error(path_ + ": dataset does not exist");
    // HDF5 prints its own error stack on failure; ours is clearer.
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    file_ = Handle(H5Fopen(path_.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose, "open " + path_ + " (not an HDF5 file?)");
    if (read_string_attribute("format") != kFormat) throw std::runtime_error(path_ + ": not an intentloop dataset");
    version_ = read_int_attribute("schema_version");
    // Older schemas label violations by the injection, not the behaviour, and
    // lack the signal states: training on them would learn the wrong thing.
    if (version_ != kDatasetSchemaVersion) {
      throw std::runtime_error(path_ + ": dataset schema version " + std::to_string(version_) + ", this build reads only version " +
                               std::to_string(kDatasetSchemaVersion) + " (bridge/DATASET.md); record it again with `intentloop record`");
    }
  }

  int version() const { return version_; }

  std::string read_string_attribute(const char* name) {
    if (H5Aexists(file_.get(), name) <= 0) throw std::runtime_error(path_ + ": attribute '" + name + "' is missing");
    Handle attr(H5Aopen(file_.get(), name, H5P_DEFAULT), H5Aclose, std::string("open attribute ") + name);
    const Handle t = string_type();
    char* value = nullptr;
    check(H5Aread(attr.get(), t.get(), &value), std::string("read attribute ") + name);
    std::string out = value != nullptr ? value : "";
    H5free_memory(value);
    return out;
  }

  int read_int_attribute(const char* name) { return static_cast<int>(read_number_attribute(name)); }

  double read_number_attribute(const char* name) {
    if (H5Aexists(file_.get(), name) <= 0) throw std::runtime_error(path_ + ": attribute '" + name + "' is missing");
    Handle attr(H5Aopen(file_.get(), name, H5P_DEFAULT), H5Aclose, std::string("open attribute ") + name);
    double v = 0;
    check(H5Aread(attr.get(), H5T_NATIVE_DOUBLE, &v), std::string("read attribute ") + name);
    return v;
  }

  Handle open(const std::string& name, hsize_t& rows) {
    if (H5Lexists(file_.get(), name.c_str(), H5P_DEFAULT) <= 0) throw std::runtime_error(path_ + ": '" + name + "' is missing");
    Handle d(H5Dopen2(file_.get(), name.c_str(), H5P_DEFAULT), H5Dclose, "open " + name);
    Handle space(H5Dget_space(d.get()), H5Sclose, "get the space of " + name);
    hsize_t dims[3] = {0, 0, 0};
    H5Sget_simple_extent_dims(space.get(), dims, nullptr);
    rows = dims[0];
    return d;
  }

  template <class T>
  std::vector<T> numbers(const std::string& name, hid_t type, std::size_t per_row, std::size_t expect_rows = SIZE_MAX) {
    hsize_t rows = 0;
    const Handle d = open(name, rows);
    if (expect_rows != SIZE_MAX && rows != expect_rows) {
      throw std::runtime_error(path_ + ": '" + name + "' has " + std::to_string(rows) + " rows, expected " +
                               std::to_string(expect_rows));
    }
    std::vector<T> out(rows * per_row);
    if (rows > 0) check(H5Dread(d.get(), type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()), "read " + name);
    return out;
  }

  std::vector<std::string> strings(const std::string& name, std::size_t expect_rows = SIZE_MAX) {
    hsize_t rows = 0;
    const Handle d = open(name, rows);
    if (expect_rows != SIZE_MAX && rows != expect_rows) {
      throw std::runtime_error(path_ + ": '" + name + "' has " + std::to_string(rows) + " rows, expected " +
                               std::to_string(expect_rows));
    }
    std::vector<char*> raw(rows, nullptr);
    const Handle t = string_type();
    if (rows > 0) check(H5Dread(d.get(), t.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, raw.data()), "read " + name);
    std::vector<std::string> out;
    out.reserve(rows);
    for (char* s : raw) {
      out.emplace_back(s != nullptr ? s : "");
      H5free_memory(s);
    }
    return out;
  }

  std::vector<DatasetRun> runs() {
    const auto names = strings("runs/scenario");
    const auto hashes = strings("runs/scenario_hash", names.size());
    const auto nets = strings("runs/net_file", names.size());
    const auto files = strings("runs/scenario_file", names.size());
    const auto seeds = numbers<std::uint64_t>("runs/seed", H5T_NATIVE_UINT64, 1, names.size());
    const auto net_hashes = strings("runs/net_hash", names.size());
    std::vector<DatasetRun> out;
    for (std::size_t i = 0; i < names.size(); ++i) out.push_back({names[i], hashes[i], seeds[i], nets[i], files[i], net_hashes[i]});
    return out;
  }

  // /nets/<hash>, verified against the hash.
  std::string embedded_net(const std::string& hash) {
    const std::string name = "nets/" + hash;
    const auto bytes = numbers<std::uint8_t>(name, H5T_NATIVE_UINT8, 1);
    std::string text(bytes.begin(), bytes.end());
    const std::string actual = content_hash(text);
    if (actual != hash) {
      throw std::runtime_error(path_ + ": the net embedded as /" + name + " has content hash " + actual +
                               ": the file is damaged or was edited; record it again");
    }
    return text;
  }

  void violations(std::vector<DatasetViolation>& out, std::vector<std::uint16_t>& runs_of) {
    const auto agents = strings("violations/agent");
    const auto types = strings("violations/type", agents.size());
    const auto details = strings("violations/detail", agents.size());
    const auto starts = numbers<double>("violations/start_s", H5T_NATIVE_DOUBLE, 1, agents.size());
    const auto ends = numbers<double>("violations/end_s", H5T_NATIVE_DOUBLE, 1, agents.size());
    runs_of = numbers<std::uint16_t>("violations/run", H5T_NATIVE_UINT16, 1, agents.size());
    for (std::size_t i = 0; i < agents.size(); ++i) {
      const auto type = violation_from_string(types[i]);
      if (!type) throw std::runtime_error(path_ + ": violations/type[" + std::to_string(i) + "] is '" + types[i] + "', not a violation type");
      out.push_back({agents[i], *type, starts[i], ends[i], details[i], {}});
    }
    const auto names = strings("violation_phases/phase");
    const auto rows = numbers<std::uint64_t>("violation_phases/violation", H5T_NATIVE_UINT64, 1, names.size());
    const auto p_starts = numbers<double>("violation_phases/start_s", H5T_NATIVE_DOUBLE, 1, names.size());
    const auto p_ends = numbers<double>("violation_phases/end_s", H5T_NATIVE_DOUBLE, 1, names.size());
    for (std::size_t i = 0; i < names.size(); ++i) {
      const auto phase = violation_phase_from_string(names[i]);
      if (!phase || rows[i] >= out.size()) {
        throw std::runtime_error(path_ + ": violation_phases row " + std::to_string(i) + " ('" + names[i] +
                                 "' of violation " + std::to_string(rows[i]) + ") names no phase or no violation");
      }
      out[rows[i]].phases.push_back({*phase, p_starts[i], p_ends[i]});
    }
  }

  void events(std::vector<DatasetEvent>& out, std::vector<std::uint16_t>& runs_of) {
    const auto times = numbers<double>("events/time_s", H5T_NATIVE_DOUBLE, 1);
    runs_of = numbers<std::uint16_t>("events/run", H5T_NATIVE_UINT16, 1, times.size());
    const auto types = strings("events/type", times.size());
    const auto agents = strings("events/agent", times.size());
    const auto others = strings("events/other", times.size());
    const auto causes = strings("events/cause", times.size());
    for (std::size_t i = 0; i < times.size(); ++i) {
      if (causes[i] != "violation" && causes[i] != "sumo") {
        throw std::runtime_error(path_ + ": events/cause[" + std::to_string(i) + "] is '" + causes[i] + "', not violation or sumo");
      }
      out.push_back({times[i], types[i], agents[i], others[i], causes[i]});
    }
  }

  // Per run; a link or time that names no run is an error naming the row.
  std::vector<DatasetSignals> signals(std::size_t runs) {
    std::vector<DatasetSignals> out(runs);
    const auto from = strings("signal_links/from_lane");
    const auto to = strings("signal_links/to_lane", from.size());
    const auto tls = strings("signal_links/traffic_light", from.size());
    const auto indices = numbers<std::int32_t>("signal_links/link_index", H5T_NATIVE_INT32, 1, from.size());
    const auto l_runs = numbers<std::uint16_t>("signal_links/run", H5T_NATIVE_UINT16, 1, from.size());
    for (std::size_t i = 0; i < from.size(); ++i) {
      if (l_runs[i] >= runs) throw std::runtime_error(path_ + ": signal_links/run[" + std::to_string(i) + "] names no run");
      out[l_runs[i]].links.push_back({from[i], to[i], tls[i], indices[i]});
    }
    const auto times = numbers<double>("signal_times/time_s", H5T_NATIVE_DOUBLE, 1);
    const auto t_runs = numbers<std::uint16_t>("signal_times/run", H5T_NATIVE_UINT16, 1, times.size());
    const auto begins = numbers<std::uint64_t>("signal_times/state_begin", H5T_NATIVE_UINT64, 1, times.size());
    const auto counts = numbers<std::uint32_t>("signal_times/state_count", H5T_NATIVE_UINT32, 1, times.size());
    const auto states = numbers<std::uint8_t>("signal_states", H5T_NATIVE_UINT8, 1);
    for (std::size_t i = 0; i < times.size(); ++i) {
      if (t_runs[i] >= runs || counts[i] != out[t_runs[i]].links.size() || begins[i] + counts[i] > states.size()) {
        throw std::runtime_error(path_ + ": signal_times row " + std::to_string(i) + " does not fit its run's links or /signal_states");
      }
      DatasetSignals& s = out[t_runs[i]];
      s.times_s.push_back(times[i]);
      for (std::uint64_t j = begins[i]; j < begins[i] + counts[i]; ++j) s.states.push_back(static_cast<char>(states[j]));
    }
    return out;
  }

  // Every /agents row, with its states: a window of its track in /states.
  // `times_s` is agents/time_s, which each row's step must match.
  std::vector<NeighbourTrack> agents(const std::vector<double>& times_s, double step_length_s) {
    const std::size_t n = times_s.size();
    const auto ids = strings("agents/agent_id", n);
    const auto classes = numbers<std::uint8_t>("agents/class", H5T_NATIVE_UINT8, 1, n);
    const auto vclasses = strings("agents/vclass", n);
    const auto steps = numbers<std::int64_t>("agents/step", H5T_NATIVE_INT64, 1, n);
    const auto tracks = numbers<std::uint64_t>("agents/track", H5T_NATIVE_UINT64, 1, n);
    const auto track_ids = strings("tracks/agent_id");
    const auto firsts = numbers<std::int64_t>("tracks/first_step", H5T_NATIVE_INT64, 1, track_ids.size());
    const auto begins = numbers<std::uint64_t>("tracks/state_begin", H5T_NATIVE_UINT64, 1, track_ids.size());
    const auto counts = numbers<std::uint32_t>("tracks/state_count", H5T_NATIVE_UINT32, 1, track_ids.size());
    const auto states = numbers<StateRow>("states", H5T_NATIVE_FLOAT, 1);  // one StateRow (9 floats) per row
    const auto valid = numbers<std::uint8_t>("state_valid", H5T_NATIVE_UINT8, 1, states.size());
    for (std::size_t k = 0; k < track_ids.size(); ++k) {
      if (begins[k] + counts[k] > states.size()) {
        throw std::runtime_error(path_ + ": tracks row " + std::to_string(k) + " runs past /states");
      }
    }
    std::vector<NeighbourTrack> out(n);
    for (std::size_t j = 0; j < n; ++j) {
      if (classes[j] > 2) throw std::runtime_error(path_ + ": agents/class[" + std::to_string(j) + "] is not 0, 1 or 2");
      if (steps[j] != std::llround(times_s[j] / step_length_s)) {
        throw std::runtime_error(path_ + ": agents/step[" + std::to_string(j) + "] is " + std::to_string(steps[j]) +
                                 ", not the step of agents/time_s (" + std::to_string(times_s[j]) + " s)");
      }
      const std::uint64_t k = tracks[j];
      const std::int64_t at = k < track_ids.size() ? steps[j] - firsts[k] : -1;
      if (k >= track_ids.size() || track_ids[k] != ids[j] || at < 0 || at >= counts[k] || valid[begins[k] + static_cast<std::uint64_t>(at)] == 0) {
        throw std::runtime_error(path_ + ": agents/track[" + std::to_string(j) + "] is not a track of " + ids[j] +
                                 " with a state at step " + std::to_string(steps[j]));
      }
      const StateWindow w = read_window(&states[begins[k]], &valid[begins[k]], firsts[k], counts[k], steps[j]);
      auto s = std::make_shared<NeighbourTrack::States>();
      split_window(w, s->track, s->future.states, s->future.valid);
      out[j] = {ids[j], static_cast<AgentClass>(classes[j]), vclasses[j], std::move(s)};
    }
    return out;
  }

  const std::string& path() const { return path_; }

 private:
  std::string path_;
  Handle file_;
  int version_ = 0;
};

}  // namespace

Dataset read_dataset(const std::filesystem::path& path, bool with_neighbours) {
  Reader r(path);
  Dataset ds;
  ds.meta.step_length_s = r.read_number_attribute("step_length_s");
  ds.meta.sample_every_s = r.read_number_attribute("sample_every_s");
  ds.meta.neighbour_radius_m = r.read_number_attribute("neighbour_radius_m");
  ds.runs = r.runs();
  const auto ids = r.strings("samples/agent_id");
  const std::size_t n = ids.size();
  const auto classes = r.numbers<std::uint8_t>("samples/class", H5T_NATIVE_UINT8, 1, n);
  const auto times = r.numbers<double>("samples/time_s", H5T_NATIVE_DOUBLE, 1, n);
  ds.sample_run = r.numbers<std::uint16_t>("samples/run", H5T_NATIVE_UINT16, 1, n);
  const auto lanes = r.strings("samples/lane_id", n);
  const auto vclasses = r.strings("samples/vclass", n);
  const auto agent_rows = r.numbers<std::uint64_t>("samples/agent_row", H5T_NATIVE_UINT64, 1, n);
  const auto begins = r.numbers<std::uint64_t>("samples/neighbour_begin", H5T_NATIVE_UINT64, 1, n);
  const auto counts = r.numbers<std::uint32_t>("samples/neighbour_count", H5T_NATIVE_UINT32, 1, n);
  const auto violations = r.numbers<std::uint8_t>("samples/violation", H5T_NATIVE_UINT8, 1, n);
  const auto violation_starts = r.numbers<double>("samples/violation_start_s", H5T_NATIVE_DOUBLE, 1, n);
  const auto deviations = r.numbers<float>("samples/deviation_m", H5T_NATIVE_FLOAT, 1, n);
  const auto phases = r.numbers<std::uint8_t>("samples/violation_phase", H5T_NATIVE_UINT8, 1, n);
  const auto contacts = r.numbers<std::uint8_t>("samples/sumo_contact", H5T_NATIVE_UINT8, 1, n);
  r.violations(ds.violations, ds.violation_run);
  r.events(ds.events, ds.event_run);
  ds.signals = r.signals(ds.runs.size());
  // /agents rows, their states shared by every sample that names them; a
  // sample's own states are its target's row.
  const auto agent_times = r.numbers<double>("agents/time_s", H5T_NATIVE_DOUBLE, 1);
  const std::vector<NeighbourTrack> agents = r.agents(agent_times, ds.meta.step_length_s);
  const auto agent_runs = r.numbers<std::uint16_t>("agents/run", H5T_NATIVE_UINT16, 1, agents.size());
  std::vector<std::uint64_t> refs;
  if (with_neighbours) refs = r.numbers<std::uint64_t>("neighbour_rows", H5T_NATIVE_UINT64, 1);
  ds.samples.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    Sample& s = ds.samples[i];
    s.agent_id = ids[i];
    if (classes[i] > 2) throw std::runtime_error(r.path() + ": samples/class[" + std::to_string(i) + "] is not 0, 1 or 2");
    s.agent_class = static_cast<AgentClass>(classes[i]);
    s.time_s = times[i];
    if (ds.sample_run[i] >= ds.runs.size()) throw std::runtime_error(r.path() + ": samples/run[" + std::to_string(i) + "] names no run");
    s.seed = ds.runs[ds.sample_run[i]].seed;
    s.lane_id = lanes[i];
    s.vclass = vclasses[i];
    if (violations[i] >= kViolationTypeCount) {
      throw std::runtime_error(r.path() + ": samples/violation[" + std::to_string(i) + "] holds " +
                               std::to_string(violations[i]) + ", not a violation type (0 to 5)");
    }
    s.violation = static_cast<ViolationType>(violations[i]);
    if (phases[i] >= kViolationPhaseCount) {
      throw std::runtime_error(r.path() + ": samples/violation_phase[" + std::to_string(i) + "] holds " +
                               std::to_string(phases[i]) + ", not a phase (0 to 5)");
    }
    s.violation_phase = static_cast<ViolationPhase>(phases[i]);
    s.violation_start_s = violation_starts[i];
    s.deviation_m = deviations[i];
    if (contacts[i] > 1) throw std::runtime_error(r.path() + ": samples/sumo_contact[" + std::to_string(i) + "] is not 0 or 1");
    s.sumo_contact = contacts[i] == 1;
    const std::uint64_t row = agent_rows[i];
    if (row >= agents.size() || agents[row].id != s.agent_id || agent_times[row] != s.time_s || agent_runs[row] != ds.sample_run[i]) {
      throw std::runtime_error(r.path() + ": samples/agent_row[" + std::to_string(i) + "] is not the row of " + s.agent_id + " at t = " +
                               std::to_string(s.time_s) + " s in /agents");
    }
    s.track = agents[row].track();
    s.future = agents[row].future().states;
    s.future_valid = agents[row].future().valid;
    if (!with_neighbours) continue;
    if (begins[i] + counts[i] > refs.size()) {
      throw std::runtime_error(r.path() + ": sample " + std::to_string(i) + "'s neighbours run past /neighbour_rows");
    }
    for (std::uint64_t ref = begins[i]; ref < begins[i] + counts[i]; ++ref) {
      const std::uint64_t j = refs[ref];
      if (j >= agents.size()) throw std::runtime_error(r.path() + ": neighbour_rows[" + std::to_string(ref) + "] names no agent");
      s.neighbours.push_back(agents[j]);
    }
  }
  return ds;
}

std::string read_embedded_net(const std::filesystem::path& dataset, const DatasetRun& run) {
  return Reader(dataset).embedded_net(run.net_hash);
}

namespace {

// Rows of `all` whose run is `run`, in order.
template <class T>
std::vector<T> of_run(const std::vector<T>& all, const std::vector<std::uint16_t>& runs, std::size_t run) {
  std::vector<T> out;
  for (std::size_t i = 0; i < all.size(); ++i) {
    if (runs[i] == run) out.push_back(all[i]);
  }
  return out;
}

}  // namespace

void merge_datasets(const std::vector<std::filesystem::path>& inputs, const std::filesystem::path& output) {
  if (inputs.empty()) throw std::invalid_argument("merge_datasets: no inputs");
  std::optional<DatasetWriter> writer;
  for (const auto& path : inputs) {
    const Dataset ds = read_dataset(path);
    if (!writer) writer.emplace(output, ds.meta);
    for (std::size_t r = 0; r < ds.runs.size(); ++r) {
      const std::uint16_t run = writer->add_run(ds.runs[r], read_embedded_net(path, ds.runs[r]));
      // One batch per sample time, as record writes them: the /agents rows and
      // their order follow from the batches.
      std::vector<Sample> batch;
      for (std::size_t i = 0; i < ds.samples.size(); ++i) {
        if (ds.sample_run[i] != r) continue;
        if (!batch.empty() && batch.back().time_s != ds.samples[i].time_s) writer->write(std::exchange(batch, {}), run);
        batch.push_back(ds.samples[i]);
      }
      writer->write(batch, run);
      writer->add_events(of_run(ds.events, ds.event_run, r), run);
      if (r < ds.signals.size()) writer->add_signals(ds.signals[r], run);
      writer->add_violations(of_run(ds.violations, ds.violation_run, r), run);
    }
  }
  writer->commit();
}

DatasetSummary summarize_dataset(const std::filesystem::path& path) {
  Reader r(path);
  DatasetSummary s;
  s.schema_version = r.version();
  s.runs = r.runs();
  const auto classes = r.numbers<std::uint8_t>("samples/class", H5T_NATIVE_UINT8, 1);
  s.samples = classes.size();
  for (std::uint8_t c : classes) {
    if (c > 2) throw std::runtime_error(r.path() + ": samples/class holds " + std::to_string(c) + ", not 0, 1 or 2");
    ++s.samples_by_class[c];
  }
  const auto event_types = r.strings("events/type");
  const auto event_causes = r.strings("events/cause", event_types.size());
  for (std::size_t i = 0; i < event_types.size(); ++i) {
    ++s.events_by_type[event_types[i]];
    if (event_types[i] == "collision") ++s.collisions_by_cause[event_causes[i]];
  }
  for (std::uint8_t c : r.numbers<std::uint8_t>("samples/sumo_contact", H5T_NATIVE_UINT8, 1, s.samples)) s.samples_with_sumo_contact += c;
  for (std::uint8_t v : r.numbers<std::uint8_t>("samples/violation", H5T_NATIVE_UINT8, 1, s.samples)) {
    if (v >= kViolationTypeCount) throw std::runtime_error(r.path() + ": samples/violation holds " + std::to_string(v) + ", not 0 to 5");
    ++s.samples_by_violation[v];
  }
  for (std::uint8_t p : r.numbers<std::uint8_t>("samples/violation_phase", H5T_NATIVE_UINT8, 1, s.samples)) {
    if (p >= kViolationPhaseCount) throw std::runtime_error(r.path() + ": samples/violation_phase holds " + std::to_string(p));
    ++s.samples_by_phase[p];
  }
  std::vector<DatasetViolation> violations;
  std::vector<std::uint16_t> runs_of;
  r.violations(violations, runs_of);
  for (const auto& v : violations) ++s.violations_by_type[static_cast<std::size_t>(v.type)];
  std::set<std::uint64_t> seeds;
  for (const auto& run : s.runs) seeds.insert(run.seed);
  s.seeds.assign(seeds.begin(), seeds.end());
  return s;
}

}  // namespace intentloop
