"""An independent DDS peer (Eclipse Cyclone DDS, PyPI `cyclonedds`) reading `ros_discovery_info`:
the topic where every ROS 2 participant lists its nodes (rmw_dds_common ParticipantEntitiesInfo,
Jazzy layout with 16-byte GIDs), which is what `ros2 node list` shows.

Usage: cyclonedds_discovery.py DOMAIN SECONDS NODE_NAME. Prints one JSON line per node seen
({"namespace", "name", "readers", "writers"}) once NODE_NAME has appeared (or SECONDS passed).
"""

import json
import sys
import time
from dataclasses import dataclass

import cyclonedds.idl.types as t
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic


@dataclass
class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
    data: t.array[t.uint8, 16]


@dataclass
class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
    node_namespace: str
    node_name: str
    reader_gid_seq: t.sequence[Gid]
    writer_gid_seq: t.sequence[Gid]


@dataclass
class ParticipantEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
    gid: Gid
    node_entities_info_seq: t.sequence[NodeEntitiesInfo]


def main() -> int:
    domain, seconds, wanted = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
    dp = DomainParticipant(domain)
    # rmw's own QoS for this topic: reliable, transient local, keep last 1.
    qos = Qos(Policy.Reliability.Reliable(max_blocking_time=1_000_000_000), Policy.Durability.TransientLocal,
              Policy.History.KeepLast(1))
    reader = DataReader(dp, Topic(dp, "ros_discovery_info", ParticipantEntitiesInfo), qos=qos)
    nodes = {}
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and wanted not in {n for (_, n) in nodes}:
        for info in reader.take(N=10):
            for n in info.node_entities_info_seq:
                nodes[(n.node_namespace, n.node_name)] = (len(n.reader_gid_seq), len(n.writer_gid_seq))
        time.sleep(0.05)
    for (ns, name), (readers, writers) in sorted(nodes.items()):
        print(json.dumps({"namespace": ns, "name": name, "readers": readers, "writers": writers}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
