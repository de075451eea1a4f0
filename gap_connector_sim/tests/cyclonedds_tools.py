"""An independent DDS peer that calls sim_node's tools: Eclipse Cyclone DDS (PyPI `cyclonedds`).

It does what a ROS 2 node on rmw_cyclonedds_cpp does, with plain DDS:

- reads the latched `/gap/tool_catalog` (DDS topic `rt/gap/tool_catalog`, type
  `gap_msgs::msg::dds_::ToolCatalog_`, reliable, transient local);
- calls `gap_msgs/srv/CallTool` services by their ROS 2 DDS names: requests on
  `rq/<service>Request` (`gap_msgs::srv::dds_::CallTool_Request_`), replies on
  `rr/<service>Reply` (`gap_msgs::srv::dds_::CallTool_Response_`), reliable, keep last 10,
  volatile, in XCDR1 (plain CDR), as rmw_cyclonedds_cpp sends them.

rmw_cyclonedds_cpp's service mapping puts a 16-byte header before the message in the payload
(`cdds_request_header_t` in its `serdata.hpp`): `uint64 guid` (the instance handle of the client's
request writer) and `int64 seq` (the client's request counter, from 1). The server copies it into
the reply, and the client keeps the replies that carry its own guid and matches them to requests
by seq. The IDL structs below therefore start with those two fields. The server must use the same
mapping: start sim_node with `RMW_IMPLEMENTATION=rmw_cyclonedds_cpp`.

Each request carries a fresh `call_id` (kept on resends); a last check sends one id three times
(see `call_id_check`).

Usage: cyclonedds_tools.py DOMAIN [SECONDS]. Prints one JSON line for the catalog, one per
call (the decoded reply) and one for the call_id check.
"""

import json
import sys
from pathlib import Path
import time
import uuid
from dataclasses import dataclass
from typing import Optional

import cyclonedds.idl.types as t
import msgpack
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts" / "peers"))
from ros_idl import Time  # noqa: E402


@dataclass
class ToolInfo(IdlStruct, typename="gap_msgs::msg::dds_::ToolInfo_"):
    name: str
    description: str
    input_schema_json: str
    tags: t.sequence[str]
    service: str


@dataclass
class ToolCatalog(IdlStruct, typename="gap_msgs::msg::dds_::ToolCatalog_"):
    stamp: Time
    node: str
    tools: t.sequence[ToolInfo]


@dataclass
class CallToolRequest(IdlStruct, typename="gap_msgs::srv::dds_::CallTool_Request_"):
    # rmw_cyclonedds_cpp's request header.
    client_guid: t.uint64
    seq: t.int64
    # gap_msgs/srv/CallTool request.
    tool: str
    args_json: str
    args_msgpack: t.sequence[t.uint8]
    call_id: str


@dataclass
class CallToolResponse(IdlStruct, typename="gap_msgs::srv::dds_::CallTool_Response_"):
    # The request's header, copied by the server.
    client_guid: t.uint64
    seq: t.int64
    # gap_msgs/srv/CallTool response.
    ok: bool
    result_json: str
    result_msgpack: t.sequence[t.uint8]
    error_type: str
    error_message: str


# XCDR1 (what ROS 2 peers send and rustdds reads); Python cyclonedds would otherwise pick XCDR2.
CDR = Policy.DataRepresentation(use_cdrv0_representation=True)
# rmw_qos_profile_services_default.
SERVICE_QOS = Qos(Policy.Reliability.Reliable(1_000_000_000), Policy.History.KeepLast(10),
                  Policy.Durability.Volatile, CDR)
# Latched, as gap publishes /gap/tool_catalog (a few serving nodes fit in the history).
CATALOG_QOS = Qos(Policy.Reliability.Reliable(1_000_000_000), Policy.History.KeepLast(8),
                  Policy.Durability.TransientLocal, CDR)


class Client:
    """A CallTool client with rmw_cyclonedds_cpp's request header."""

    def __init__(self, dp: DomainParticipant, service: str):
        base = service.lstrip("/")
        self.writer = DataWriter(dp, Topic(dp, f"rq/{base}Request", CallToolRequest), qos=SERVICE_QOS)
        self.reader = DataReader(dp, Topic(dp, f"rr/{base}Reply", CallToolResponse), qos=SERVICE_QOS)
        # As rmw_cyclonedds_cpp: the request writer's instance handle identifies the client.
        self.guid = self.writer.get_instance_handle() & 0xFFFF_FFFF_FFFF_FFFF
        self.seq = 0

    def matched(self) -> bool:
        return bool(self.writer.get_matched_subscriptions()) and bool(self.reader.get_matched_publications())

    def call(self, tool: str, args: dict, deadline: float, attempt_secs: float = 5.0,
             call_id: Optional[str] = None) -> Optional[CallToolResponse]:
        """Sends the request (again, with a new seq and the same call_id, if no reply comes within
        attempt_secs). Each call gets a fresh call_id unless one is given."""
        call_id = str(uuid.uuid4()) if call_id is None else call_id
        while time.monotonic() < deadline and not self.matched():
            time.sleep(0.02)
        # Our reader may be matched before the server's writer has matched it.
        time.sleep(0.3)
        while time.monotonic() < deadline:
            self.seq += 1
            self.writer.write(CallToolRequest(client_guid=self.guid, seq=self.seq, tool=tool,
                                              args_json=json.dumps(args), args_msgpack=[], call_id=call_id))
            give_up = min(deadline, time.monotonic() + attempt_secs)
            while time.monotonic() < give_up:
                for reply in self.reader.take(N=10):
                    if reply.client_guid == self.guid and reply.seq == self.seq:
                        return reply
                time.sleep(0.01)
        return None


def read_catalog(dp: DomainParticipant, node: str, deadline: float) -> Optional[ToolCatalog]:
    reader = DataReader(dp, Topic(dp, "rt/gap/tool_catalog", ToolCatalog), qos=CATALOG_QOS)
    while time.monotonic() < deadline:
        for c in reader.take(N=8):
            if c.node == node and c.tools:
                return c
        time.sleep(0.02)
    return None


def ndarray_summary(a) -> dict:
    """Shape, dtype and byte count of an n-d array in the openpi msgpack convention."""
    return {"shape": list(a["shape"]), "dtype": a["dtype"], "bytes": len(a["data"]),
            "ndarray": a.get("__ndarray__") is True}


def str_keys(v):
    """Decodes the binary keys of msgpack maps (openpi n-d arrays use them) to str."""
    if isinstance(v, dict):
        return {(k.decode() if isinstance(k, bytes) else k): str_keys(x) for k, x in v.items()}
    if isinstance(v, list):
        return [str_keys(x) for x in v]
    return v


def reply_line(tool: str, reply: Optional[CallToolResponse], seconds: float) -> dict:
    if reply is None:
        return {"tool": tool, "replied": False}
    line = {"tool": tool, "replied": True, "ok": reply.ok, "error_type": reply.error_type,
            "error_message": reply.error_message, "result_json_len": len(reply.result_json),
            "result_msgpack_len": len(reply.result_msgpack), "secs": round(seconds, 3)}
    result = json.loads(reply.result_json) if reply.result_json else {}
    if reply.result_msgpack:
        result.update(str_keys(msgpack.unpackb(bytes(reply.result_msgpack), raw=False)))
    if tool == "robot.get_ee_pose":
        line["pose"] = result.get("pose")
    elif tool == "robot.get_observation":
        line["cameras"] = [
            {"name": c["name"], **{k: ndarray_summary(c[k]) for k in ("rgb", "depth", "segmentation") if k in c}}
            for c in result.get("cameras", [])
        ]
        line["arms"] = len(result.get("arms", []))
    else:
        line["result"] = result
    return line


def main() -> int:
    domain = int(sys.argv[1])
    seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 60.0
    deadline = time.monotonic() + seconds
    dp = DomainParticipant(domain)
    catalog = read_catalog(dp, "/sim_node", deadline)
    if catalog is None:
        print(json.dumps({"topic": "gap/tool_catalog", "received": False}))
        return 1
    services = {i.name: i.service for i in catalog.tools}
    print(json.dumps({"topic": "gap/tool_catalog", "received": True, "node": catalog.node,
                      "tools": [i.name for i in catalog.tools], "services": services}), flush=True)
    all_ok = True
    for tool in ("robot.get_ee_pose", "robot.get_observation"):
        client = Client(dp, services[tool])
        start = time.monotonic()
        reply = client.call(tool, {}, deadline)
        print(json.dumps(reply_line(tool, reply, time.monotonic() - start)), flush=True)
        all_ok = all_ok and reply is not None and reply.ok
    line = call_id_check(Client(dp, services["robot.get_ee_pose"]), deadline)
    print(json.dumps(line), flush=True)
    return 0 if all_ok and line["replied"] else 1


def call_id_check(client: Client, deadline: float) -> dict:
    """One call_id three times from one client: the repeat is answered from the first call, and
    the id reused for other arguments is refused (what a server that ignored the id would run)."""
    call_id = str(uuid.uuid4())
    first = client.call("robot.get_ee_pose", {}, deadline, call_id=call_id)
    repeat = client.call("robot.get_ee_pose", {}, deadline, call_id=call_id)
    reused = client.call("robot.get_ee_pose", {"arm": 1}, deadline, call_id=call_id)
    if first is None or repeat is None or reused is None:
        return {"check": "call_id", "replied": False}
    return {"check": "call_id", "replied": True, "first_ok": first.ok,
            "repeat_identical": (repeat.ok, repeat.result_json) == (first.ok, first.result_json),
            "reused_ok": reused.ok, "reused_error_type": reused.error_type,
            "reused_error_message": reused.error_message}


if __name__ == "__main__":
    sys.exit(main())
