"""A stdio-msgpack tool bundle written against the public wire contract of gap.

Frames: 4-byte big-endian length, then one msgpack map. n-d arrays are msgpack-numpy maps with
bin keys (b"__ndarray__", b"data", b"dtype", b"shape").
"""
import os
import struct
import sys
import threading
import time

import msgpack
import numpy as np

out_lock = threading.Lock()


def read_frame(stream):
    header = stream.read(4)
    if len(header) < 4:
        return None
    (length,) = struct.unpack(">I", header)
    return msgpack.unpackb(stream.read(length), raw=False, strict_map_key=False)


def write_frame(obj):
    payload = msgpack.packb(obj, use_bin_type=True)
    with out_lock:
        sys.stdout.buffer.write(struct.pack(">I", len(payload)) + payload)
        sys.stdout.buffer.flush()


def decode_array(obj):
    if isinstance(obj, dict) and obj.get(b"__ndarray__"):
        return np.frombuffer(obj[b"data"], dtype=np.dtype(obj[b"dtype"])).reshape(obj[b"shape"])
    return obj


def encode_array(arr):
    arr = np.ascontiguousarray(arr)
    return {b"__ndarray__": True, b"data": arr.tobytes(), b"dtype": arr.dtype.str, b"shape": list(arr.shape)}


TOOLS = [
    {"name": "echo", "description": "Returns its arguments.",
     "input_schema": {"type": "object", "additionalProperties": True}, "tags": []},
    {"name": "array_stats", "description": "Sum and shape of an array, plus the array doubled.",
     "input_schema": {"type": "object", "properties": {"array": {}}, "required": ["array"],
                      "additionalProperties": False}, "tags": ["perception"]},
    {"name": "fail", "description": "Always fails with PerceptionFailed.",
     "input_schema": {"type": "object", "properties": {"message": {"type": "string"}},
                      "additionalProperties": False}, "tags": []},
    {"name": "slow", "description": "Sleeps, then answers (for concurrency).",
     "input_schema": {"type": "object", "properties": {"secs": {"type": "number"}, "tag": {}},
                      "required": ["secs"], "additionalProperties": False}, "tags": []},
    {"name": "die", "description": "Exits the process mid-call.",
     "input_schema": {"type": "object", "properties": {}, "additionalProperties": False}, "tags": []},
]


def call(tool, args):
    if tool == "echo":
        return args
    if tool == "array_stats":
        arr = decode_array(args["array"])
        return {"sum": float(arr.sum()), "shape": list(arr.shape), "dtype": arr.dtype.str,
                "doubled": encode_array(arr * 2)}
    if tool == "fail":
        raise LookupError(args.get("message", "nothing found"))
    if tool == "slow":
        start = time.time()
        time.sleep(args["secs"])
        return {"tag": args.get("tag"), "started": start, "finished": time.time()}
    if tool == "die":
        os._exit(3)
    raise KeyError(tool)


def handle(msg):
    try:
        result = call(msg["tool"], msg.get("args", {}))
        write_frame({"id": msg["id"], "ok": True, "result": result})
    except LookupError as e:
        write_frame({"id": msg["id"], "ok": False, "error": {"type": "PerceptionFailed", "message": str(e)}})
    except Exception as e:  # noqa: BLE001 - every failure is reported to the engine
        write_frame({"id": msg["id"], "ok": False, "error": {"type": type(e).__name__, "message": str(e)}})


def main():
    stdin = sys.stdin.buffer
    while True:
        msg = read_frame(stdin)
        if msg is None or msg.get("op") == "shutdown":
            return
        if msg.get("op") == "list":
            write_frame({"tools": TOOLS})
        elif msg.get("op") == "call":
            threading.Thread(target=handle, args=(msg,), daemon=True).start()


if __name__ == "__main__":
    main()
