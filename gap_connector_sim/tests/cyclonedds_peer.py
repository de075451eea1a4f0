"""An independent DDS peer for sim_node: Eclipse Cyclone DDS (PyPI `cyclonedds`).

Subscribes, best effort, to `rt/joint_states` and `rt/agentview/image_raw` using the ROS 2 DDS
type names (`sensor_msgs::msg::dds_::JointState_`, ...) declared here as IDL dataclasses, and
prints one JSON line per topic with what it received. Usage: cyclonedds_peer.py DOMAIN [SECONDS].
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
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: t.int32
    nanosec: t.uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header
    name: t.sequence[str]
    position: t.sequence[t.float64]
    velocity: t.sequence[t.float64]
    effort: t.sequence[t.float64]


@dataclass
class Image(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
    header: Header
    height: t.uint32
    width: t.uint32
    encoding: str
    is_bigendian: t.uint8
    step: t.uint32
    data: t.sequence[t.uint8]


def main() -> int:
    domain = int(sys.argv[1])
    seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 30.0
    dp = DomainParticipant(domain)
    qos = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5))
    js_reader = DataReader(dp, Topic(dp, "rt/joint_states", JointState), qos=qos)
    img_reader = DataReader(dp, Topic(dp, "rt/agentview/image_raw", Image), qos=qos)
    joint_states, images = [], []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and (len(joint_states) < 5 or not images):
        joint_states.extend(js_reader.take(N=10))
        images.extend(img_reader.take(N=2))
        time.sleep(0.02)
    if joint_states:
        js = joint_states[-1]
        print(json.dumps({
            "topic": "joint_states",
            "count": len(joint_states),
            "names": list(js.name),
            "positions": len(js.position),
            "stamp": js.header.stamp.sec + js.header.stamp.nanosec * 1e-9,
        }))
    if images:
        im = images[-1]
        print(json.dumps({
            "topic": "agentview/image_raw",
            "count": len(images),
            "width": im.width,
            "height": im.height,
            "encoding": im.encoding,
            "step": im.step,
            "len": len(im.data),
            "frame_id": im.header.frame_id,
        }))
    sys.stdout.flush()
    return 0 if joint_states and images else 1


if __name__ == "__main__":
    sys.exit(main())
