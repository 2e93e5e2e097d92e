#!/usr/bin/env python3
"""Independent facts about a SUMO net, for cross-checking intentloop's converter.

Counts come from xml.etree (every <lane> element, by its edge's function);
topology and permissions from sumolib, SUMO's own Python reader. Prints JSON.
"""
import json
import os
import sys
import xml.etree.ElementTree as ET

sys.path.append(os.path.join(os.environ.get("SUMO_HOME", "/usr/share/sumo"), "tools"))
import sumolib  # noqa: E402

MOTOR = {"private", "emergency", "authority", "army", "vip", "passenger", "hov", "taxi", "bus", "coach",
         "delivery", "truck", "trailer", "motorcycle", "moped", "evehicle", "custom1", "custom2"}


def main(path):
    by_function = {"normal": 0, "internal": 0, "crossing": 0, "walkingarea": 0}
    lanes = 0
    for edge in ET.parse(path).getroot().iter("edge"):
        function = edge.get("function", "normal")
        function = "normal" if function == "connector" else function
        n = len(edge.findall("lane"))
        by_function[function] += n
        lanes += n

    net = sumolib.net.readNet(path, withInternal=True, withPedestrianConnections=True)
    by_class = {"vehicle": 0, "cyclist": 0, "pedestrian": 0, "any_motor_vehicle": 0}
    road = sorted(MOTOR) + ["bicycle", "pedestrian"]
    by_vclass = {v: 0 for v in road}
    successors = {}
    opposites = {}
    for edge in net.getEdges(withInternal=True):
        for lane in edge.getLanes():
            perms = set(lane.getPermissions())
            by_class["vehicle"] += "passenger" in perms
            by_class["any_motor_vehicle"] += bool(perms & MOTOR)
            for v in perms & set(road):
                by_vclass[v] += 1
            by_class["cyclist"] += "bicycle" in perms
            by_class["pedestrian"] += "pedestrian" in perms
            succ = set()
            for c in lane.getOutgoing():
                succ.add(c.getViaLaneID() or c.getToLane().getID())
            successors[lane.getID()] = sorted(succ)
            neigh = lane.getNeigh()
            if neigh is not None:
                opposites[lane.getID()] = neigh if isinstance(neigh, str) else neigh.getID()
    json.dump({"lanes": lanes, "lanes_by_function": by_function, "lanes_by_class": by_class, "lanes_by_vclass": by_vclass,
               "successors": successors, "opposites": opposites}, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1])
