#!/usr/bin/env python3
"""Independent check of a dataset's signal states: runs SUMO (libsumo, from
Debian's python3 bindings) on the run's net alone, with no traffic, and
compares every stored link state with getRedYellowGreenState at the same
times. Fixed-time lights (netgenerate's, the default) do not depend on the
traffic, so they must agree exactly. Usage: check_signals.py DATA.h5"""
import os, sys, tempfile
sys.path.append(os.path.join(os.environ.get("SUMO_HOME", "/usr/share/sumo"), "tools"))
import h5py
import libsumo

f = h5py.File(sys.argv[1], "r")
dec = lambda a: [x.decode() if isinstance(x, bytes) else x for x in a]
# The net embedded in the dataset, not the recorded path: the check needs no cache.
net_file = tempfile.NamedTemporaryFile(suffix=".net.xml")
net_file.write(f["nets/" + dec(f["runs/net_hash"][:])[0]][:].tobytes())
net_file.flush()
net = net_file.name
tls, idx = dec(f["signal_links/traffic_light"][:]), f["signal_links/link_index"][:]
times, begins, counts = f["signal_times/time_s"][:], f["signal_times/state_begin"][:], f["signal_times/state_count"][:]
states = f["signal_states"][:]
assert len(tls) > 0 and len(times) > 0, "no signals stored"
libsumo.start(["sumo", "-n", net, "--no-step-log", "--no-warnings", "--step-length", "0.1"])
checked = mismatched = 0
for t, b, c in zip(times, begins, counts):
    while libsumo.simulation.getTime() < t - 1e-6:
        libsumo.simulationStep()
    for k in range(int(c)):
        want = libsumo.trafficlight.getRedYellowGreenState(tls[k])[idx[k]]
        checked += 1
        if chr(states[int(b) + k]) != want:
            mismatched += 1
libsumo.close()
print(f"checked {checked} link states at {len(times)} times, {mismatched} differ")
sys.exit(1 if mismatched or checked == 0 else 0)
