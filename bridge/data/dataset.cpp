#include "bridge/data/dataset.hpp"

#include <hdf5.h>

#include "bridge/data/hdf5_util.hpp"
#include "bridge/data/state_tracks.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <utility>

#include "common/atomic_file.hpp"
#include "common/content_hash.hpp"
#include "common/read_file.hpp"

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

// /signal_links, /signal_times and /signal_states (bridge/data/DATASET.md).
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
  Table(links.get(), str, l_runs.size())
      .numbers("run", l_runs)
      .strings("from_lane", from)
      .strings("to_lane", to)
      .strings("traffic_light", tls)
      .numbers("link_index", indices);
  links.reset();
  Handle when(H5Gcreate2(root, "signal_times", H5P_DEFAULT, gcpl, H5P_DEFAULT), H5Gclose, "create /signal_times");
  Table(when.get(), str, t_runs.size())
      .numbers("run", t_runs)
      .numbers("time_s", times)
      .numbers("state_begin", begins)
      .numbers("state_count", counts);
  when.reset();
  Table(root, str, states.size()).numbers("signal_states", states);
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

  struct AgentRows;
  void append_samples(const std::vector<Sample>& batch, std::uint16_t run_index, const std::vector<std::uint64_t>& rows,
                      const std::vector<std::uint64_t>& begins);
  void write_tracks(std::vector<StateTrack> closed);
  void write_track_table(hid_t root, hid_t gcpl);
  void write_header(hid_t root) const;
  void write_runs(hid_t root, hid_t gcpl) const;
  void write_events(hid_t root, hid_t gcpl) const;
  void write_violations(hid_t root, hid_t gcpl) const;
  void close_and_rename();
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

// The /agents rows a batch adds. Agents are stored once per (run, time); a
// sample names its neighbours by row there, so their states are not repeated
// per sample. A row's states are a window of its agent's track in /states.
struct DatasetWriter::Impl::AgentRows {
  Impl& m;
  std::map<std::pair<double, std::string>, std::uint64_t> row;
  std::vector<std::string> ids, vclasses;
  std::vector<std::uint8_t> classes;
  std::vector<double> times;
  std::vector<std::int64_t> steps;
  std::vector<std::uint64_t> tracks;

  std::uint64_t row_of(double time_s, const std::string& id, AgentClass c, const std::string& vclass, const Past& past,
                       const std::array<StateRow, kFutureSteps>& future, const std::array<std::uint8_t, kFutureSteps>& future_valid) {
    auto [it, fresh] = row.try_emplace({time_s, id}, m.agents_written + ids.size());
    if (fresh) {
      const std::int64_t step = std::llround(time_s / m.meta.step_length_s);
      ids.push_back(id);
      classes.push_back(static_cast<std::uint8_t>(c));
      vclasses.push_back(vclass);
      times.push_back(time_s);
      steps.push_back(step);
      tracks.push_back(m.builder.add(id, step, window_of(past, future, future_valid)));
    }
    return it->second;
  }

  void append(std::uint16_t run) {
    const auto na = static_cast<hsize_t>(ids.size());
    const auto id_ptrs = c_strings(ids), vclass_ptrs = c_strings(vclasses);
    m.a_agent_id.append(id_ptrs.data(), na);
    m.a_class.append(classes.data(), na);
    m.a_vclass.append(vclass_ptrs.data(), na);
    const std::vector<std::uint16_t> runs(ids.size(), run);
    m.a_run.append(runs.data(), na);
    m.a_time_s.append(times.data(), na);
    m.a_step.append(steps.data(), na);
    m.a_track.append(tracks.data(), na);
  }
};

void DatasetWriter::Impl::append_samples(const std::vector<Sample>& batch, std::uint16_t run_index,
                                         const std::vector<std::uint64_t>& rows, const std::vector<std::uint64_t>& begins) {
  const auto n = static_cast<hsize_t>(batch.size());
  // The pointers point into the batch's own strings.
  const auto id_ptrs = column_of(batch, [](const Sample& s) { return s.agent_id.c_str(); });
  const auto lane_ptrs = column_of(batch, [](const Sample& s) { return s.lane_id.c_str(); });
  const auto vclass_ptrs = column_of(batch, [](const Sample& s) { return s.vclass.c_str(); });
  agent_id.append(id_ptrs.data(), n);
  agent_class.append(column_of(batch, [](const Sample& s) { return static_cast<std::uint8_t>(s.agent_class); }).data(), n);
  vclass.append(vclass_ptrs.data(), n);
  time_s.append(column_of(batch, [](const Sample& s) { return s.time_s; }).data(), n);
  run.append(std::vector<std::uint16_t>(batch.size(), run_index).data(), n);
  lane_id.append(lane_ptrs.data(), n);
  agent_row.append(rows.data(), n);
  neighbour_begin.append(begins.data(), n);
  neighbour_count.append(column_of(batch, [](const Sample& s) { return static_cast<std::uint32_t>(s.neighbours.size()); }).data(), n);
  violation.append(column_of(batch, [](const Sample& s) { return static_cast<std::uint8_t>(s.violation); }).data(), n);
  violation_phase.append(column_of(batch, [](const Sample& s) { return static_cast<std::uint8_t>(s.violation_phase); }).data(), n);
  violation_start_s.append(column_of(batch, [](const Sample& s) { return s.violation_start_s; }).data(), n);
  deviation_m.append(column_of(batch, [](const Sample& s) { return static_cast<float>(s.deviation_m); }).data(), n);
  sumo_contact.append(column_of(batch, [](const Sample& s) { return static_cast<std::uint8_t>(s.sumo_contact ? 1 : 0); }).data(), n);
}

void DatasetWriter::write(const std::vector<Sample>& batch, std::uint16_t run) {
  Impl& m = *impl_;
  if (batch.empty()) return;
  if (m.open_run != run) {
    m.write_tracks(m.builder.close_all());
    m.open_run = run;
  }
  Impl::AgentRows agents{m};
  std::vector<std::uint64_t> rows, begins, refs;
  for (const Sample& s : batch) {
    rows.push_back(agents.row_of(s.time_s, s.agent_id, s.agent_class, s.vclass, s.past, s.future, s.future_valid));
    begins.push_back(m.refs_written + refs.size());
    for (const Neighbour& nb : s.neighbours) {
      refs.push_back(agents.row_of(s.time_s, nb.id, nb.agent_class, nb.vclass, nb.past(), nb.future().states, nb.future().valid));
    }
  }
  static_assert(sizeof(StateRow) == kStateFields * sizeof(float), "StateRow must be packed floats");
  m.append_samples(batch, run, rows, begins);
  agents.append(run);
  m.neighbour_rows.append(refs.data(), static_cast<hsize_t>(refs.size()));
  m.written += batch.size();
  m.agents_written += agents.ids.size();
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
  Table(group.get(), str.get(), tracks.size())
      .numbers("run", column_of(tracks, [](const TrackRow& t) { return t.run; }))
      .strings("agent_id", column_of(tracks, [](const TrackRow& t) { return t.agent_id; }))
      .numbers("first_step", column_of(tracks, [](const TrackRow& t) { return t.first_step; }))
      .numbers("state_begin", column_of(tracks, [](const TrackRow& t) { return t.state_begin; }))
      .numbers("state_count", column_of(tracks, [](const TrackRow& t) { return t.state_count; }));
}

void DatasetWriter::Impl::write_header(hid_t root) const {
  write_string_attribute(root, "format", kFormat);
  const int version = kDatasetSchemaVersion;
  write_attribute(root, "schema_version", H5T_NATIVE_INT, &version);
  write_attribute(root, "step_length_s", H5T_NATIVE_DOUBLE, &meta.step_length_s);
  write_attribute(root, "sample_every_s", H5T_NATIVE_DOUBLE, &meta.sample_every_s);
  write_attribute(root, "neighbour_radius_m", H5T_NATIVE_DOUBLE, &meta.neighbour_radius_m);
  const int hist = kHistorySteps, fut = kFutureSteps;
  write_attribute(root, "history_steps", H5T_NATIVE_INT, &hist);
  write_attribute(root, "future_steps", H5T_NATIVE_INT, &fut);
  std::string fields;
  for (const char* f : kStateFieldNames) fields += (fields.empty() ? "" : ",") + std::string(f);
  write_string_attribute(root, "state_fields", fields);
  write_string_attribute(root, "classes", "0=vehicle,1=cyclist,2=pedestrian");
}

// /runs, and each run's net under /nets by its hash.
void DatasetWriter::Impl::write_runs(hid_t root, hid_t gcpl) const {
  Handle group(H5Gcreate2(root, "runs", H5P_DEFAULT, gcpl, H5P_DEFAULT), H5Gclose, "create /runs");
  Table(group.get(), str.get(), runs.size())
      .strings("scenario", column_of(runs, [](const DatasetRun& r) { return r.scenario; }))
      .strings("scenario_hash", column_of(runs, [](const DatasetRun& r) { return r.scenario_hash; }))
      .strings("net_file", column_of(runs, [](const DatasetRun& r) { return r.net_file; }))
      .strings("scenario_file", column_of(runs, [](const DatasetRun& r) { return r.scenario_file; }))
      .numbers("seed", column_of(runs, [](const DatasetRun& r) { return r.seed; }))
      .strings("net_hash", column_of(runs, [](const DatasetRun& r) { return r.net_hash; }));
  group.reset();
  Handle nets_group(H5Gcreate2(root, "nets", H5P_DEFAULT, gcpl, H5P_DEFAULT), H5Gclose, "create /nets");
  for (const auto& [hash, bytes] : nets) write_blob(nets_group.get(), hash, bytes);  // std::map: in hash order
}

void DatasetWriter::Impl::write_events(hid_t root, hid_t gcpl) const {
  Handle group(H5Gcreate2(root, "events", H5P_DEFAULT, gcpl, H5P_DEFAULT), H5Gclose, "create /events");
  Table(group.get(), str.get(), events.size())
      .numbers("time_s", column_of(events, [](const DatasetEvent& e) { return e.time_s; }))
      .numbers("run", event_runs)
      .strings("type", column_of(events, [](const DatasetEvent& e) { return e.type; }))
      .strings("agent", column_of(events, [](const DatasetEvent& e) { return e.agent; }))
      .strings("other", column_of(events, [](const DatasetEvent& e) { return e.other; }))
      .strings("cause", column_of(events, [](const DatasetEvent& e) { return e.cause; }));
}

// /violations, and /violation_phases: each phase with its violation's row.
void DatasetWriter::Impl::write_violations(hid_t root, hid_t gcpl) const {
  Handle group(H5Gcreate2(root, "violations", H5P_DEFAULT, gcpl, H5P_DEFAULT), H5Gclose, "create /violations");
  Table(group.get(), str.get(), violations.size())
      .numbers("run", violation_runs)
      .strings("agent", column_of(violations, [](const DatasetViolation& v) { return v.agent; }))
      .strings("type", column_of(violations, [](const DatasetViolation& v) { return std::string(to_string(v.type)); }))
      .numbers("start_s", column_of(violations, [](const DatasetViolation& v) { return v.start_s; }))
      .numbers("end_s", column_of(violations, [](const DatasetViolation& v) { return v.end_s; }))
      .strings("detail", column_of(violations, [](const DatasetViolation& v) { return v.detail; }));
  group.reset();
  std::vector<std::uint64_t> p_rows;
  std::vector<std::string> p_names;
  std::vector<double> p_starts, p_ends;
  for (std::size_t i = 0; i < violations.size(); ++i) {
    for (const PhaseSpan& p : violations[i].phases) {
      p_rows.push_back(i);
      p_names.emplace_back(to_string(p.phase));
      p_starts.push_back(p.start_s);
      p_ends.push_back(p.end_s);
    }
  }
  Handle phases(H5Gcreate2(root, "violation_phases", H5P_DEFAULT, gcpl, H5P_DEFAULT), H5Gclose, "create /violation_phases");
  Table(phases.get(), str.get(), p_rows.size())
      .numbers("violation", p_rows)
      .strings("phase", p_names)
      .numbers("start_s", p_starts)
      .numbers("end_s", p_ends);
}

// Closes every dataset and the file, then moves the finished file into place.
void DatasetWriter::Impl::close_and_rename() {
  for (Column* column : {&agent_id, &agent_class, &vclass, &a_vclass, &time_s, &run, &lane_id, &agent_row, &neighbour_begin,
                         &neighbour_count, &violation, &violation_phase, &violation_start_s, &deviation_m, &sumo_contact,
                         &a_agent_id, &a_class, &a_run, &a_time_s, &a_step, &a_track, &neighbour_rows, &states, &state_valid}) {
    *column = Column();
  }
  samples.reset();
  neighbours.reset();
  str.reset();
  check(H5Fflush(file.get(), H5F_SCOPE_GLOBAL), "flush " + temp.string());
  file.reset();
  std::filesystem::rename(temp, destination);
  committed = true;
}

void DatasetWriter::commit() {
  Impl& m = *impl_;
  const hid_t root = m.file.get();
  m.write_header(root);
  const Handle gcpl = group_props();
  m.write_tracks(m.builder.close_all());
  m.write_track_table(root, gcpl.get());
  m.write_runs(root, gcpl.get());
  m.write_events(root, gcpl.get());
  m.write_violations(root, gcpl.get());
  write_signals(root, gcpl.get(), m.str.get(), m.signals);
  m.close_and_rename();
}

namespace {

using namespace hdf5;

// Whether rows begin … begin + count - 1 lie within `size` rows, tested so
// that a damaged begin near 2^64 cannot wrap the sum round.
bool fits(std::uint64_t begin, std::uint64_t count, std::uint64_t size) { return begin <= size && count <= size - begin; }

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
                               std::to_string(kDatasetSchemaVersion) + " (bridge/data/DATASET.md); record it again with `intentloop record`");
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
      if (t_runs[i] >= runs || counts[i] != out[t_runs[i]].links.size() || !fits(begins[i], counts[i], states.size())) {
        throw std::runtime_error(path_ + ": signal_times row " + std::to_string(i) + " does not fit its run's links or /signal_states");
      }
      DatasetSignals& s = out[t_runs[i]];
      s.times_s.push_back(times[i]);
      for (std::uint64_t j = begins[i]; j < begins[i] + counts[i]; ++j) s.states.push_back(static_cast<char>(states[j]));
    }
    return out;
  }

  // A step beyond any recording (a year of 1 ms steps): steps are checked
  // against it before they are subtracted, so damaged ones cannot overflow.
  static constexpr std::int64_t kLastStep = std::int64_t{1} << 40;

  // Every /agents row, with its states: a window of its track in /states.
  // `times_s` is agents/time_s, which each row's step must match.
  std::vector<Neighbour> agents(const std::vector<double>& times_s, double step_length_s) {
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
      if (!fits(begins[k], counts[k], states.size())) {
        throw std::runtime_error(path_ + ": tracks row " + std::to_string(k) + " runs past /states");
      }
      if (firsts[k] < 0 || firsts[k] > kLastStep) {
        throw std::runtime_error(path_ + ": tracks/first_step[" + std::to_string(k) + "] is " + std::to_string(firsts[k]) +
                                 ", not a step from 0 to " + std::to_string(kLastStep));
      }
    }
    std::vector<Neighbour> out(n);
    for (std::size_t j = 0; j < n; ++j) {
      if (classes[j] > 2) throw std::runtime_error(path_ + ": agents/class[" + std::to_string(j) + "] is not 0, 1 or 2");
      if (steps[j] < 0 || steps[j] > kLastStep || steps[j] != std::llround(times_s[j] / step_length_s)) {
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
      auto s = std::make_shared<Neighbour::States>();
      split_window(w, s->past, s->future.states, s->future.valid);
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
  const std::vector<Neighbour> agents = r.agents(agent_times, ds.meta.step_length_s);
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
    s.past = agents[row].past();
    s.future = agents[row].future().states;
    s.future_valid = agents[row].future().valid;
    if (!with_neighbours) continue;
    if (!fits(begins[i], counts[i], refs.size())) {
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
