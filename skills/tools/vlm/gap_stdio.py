"""gap's stdio-msgpack tool-bundle protocol, in the Python standard library alone.

The engine starts the bundle's `gap.serving.command` and talks over stdin/stdout (the contract
is documented in gap_executor/src/bundle.rs):

- a frame is a 4-byte big-endian length, then one msgpack map;
- `{"op": "list"}` -> `{"tools": [{"name", "description", "input_schema", "tags"}]}`;
- `{"op": "call", "id", "tool", "args"}` -> `{"id", "ok": true, "result"}` or
  `{"id", "ok": false, "error": {"type", "message"}}` (calls run concurrently, matched by id);
- `{"op": "shutdown"}` or a closed stdin ends the bundle.

n-d arrays travel as msgpack-numpy maps with *bin* keys (`__ndarray__`, `data`, `dtype`,
`shape`); they decode to `NdArray` (raw bytes, numpy dtype string, shape) and `to_numpy()` gives
a numpy array when numpy is installed. Nothing here needs a package from PyPI, so a bundle built
on this file runs with any `python3`.

Usage:

    import gap_stdio

    def hello(args):
        return {"greeting": "hello " + args["name"]}

    gap_stdio.serve([{"name": "hello", "description": "Greets.", "input_schema": {...},
                      "tags": []}], {"hello": hello})

A handler raises `gap_stdio.ToolFailure(message, "PerceptionFailed")` to fail with a gap
failure type (ToolError, PerceptionFailed, PlanningFailed, GraspFailed, ValidationFailed,
VerificationFailed); any other exception is reported as a ToolError with its class name.
"""

import struct
import sys
import threading

__all__ = ["NdArray", "ToolFailure", "packb", "unpackb", "serve"]


class ToolFailure(Exception):
    """A tool failure with a gap failure type."""

    def __init__(self, message, kind="ToolError"):
        super().__init__(message)
        self.kind = kind


class NdArray:
    """An n-d array as it crosses the wire: raw C-order bytes, a numpy dtype string, a shape."""

    def __init__(self, data, dtype, shape):
        self.data = bytes(data)
        self.dtype = dtype
        self.shape = [int(d) for d in shape]

    @classmethod
    def from_numpy(cls, arr):
        import numpy as np  # optional: only bundles that use numpy call this

        arr = np.ascontiguousarray(arr)
        return cls(arr.tobytes(), arr.dtype.str, list(arr.shape))

    def to_numpy(self):
        import numpy as np

        return np.frombuffer(self.data, dtype=np.dtype(self.dtype)).reshape(self.shape)

    def __repr__(self):
        return f"<ndarray shape={tuple(self.shape)} dtype={self.dtype}>"


# --- msgpack (the subset gap uses: nil, bool, int, float, str, bin, array, map) ---------------


def _pack(obj, out):
    if obj is None:
        out.append(0xC0)
    elif obj is True:
        out.append(0xC3)
    elif obj is False:
        out.append(0xC2)
    elif isinstance(obj, int):
        if 0 <= obj < 0x80:
            out.append(obj)
        elif -32 <= obj < 0:
            out.append(obj & 0xFF)
        elif 0 <= obj < 1 << 64:
            for limit, code, fmt in ((1 << 8, 0xCC, ">B"), (1 << 16, 0xCD, ">H"), (1 << 32, 0xCE, ">I")):
                if obj < limit:
                    out += bytes([code]) + struct.pack(fmt, obj)
                    break
            else:
                out += b"\xcf" + struct.pack(">Q", obj)
        elif -(1 << 63) <= obj < 0:
            for limit, code, fmt in ((1 << 7, 0xD0, ">b"), (1 << 15, 0xD1, ">h"), (1 << 31, 0xD2, ">i")):
                if obj >= -limit:
                    out += bytes([code]) + struct.pack(fmt, obj)
                    break
            else:
                out += b"\xd3" + struct.pack(">q", obj)
        else:
            raise OverflowError(f"integer {obj} does not fit msgpack")
    elif isinstance(obj, float):
        out += b"\xcb" + struct.pack(">d", obj)
    elif isinstance(obj, str):
        raw = obj.encode("utf-8")
        n = len(raw)
        if n < 32:
            out.append(0xA0 | n)
        elif n < 1 << 8:
            out += bytes([0xD9, n])
        elif n < 1 << 16:
            out += b"\xda" + struct.pack(">H", n)
        else:
            out += b"\xdb" + struct.pack(">I", n)
        out += raw
    elif isinstance(obj, (bytes, bytearray, memoryview)):
        raw = bytes(obj)
        n = len(raw)
        if n < 1 << 8:
            out += bytes([0xC4, n])
        elif n < 1 << 16:
            out += b"\xc5" + struct.pack(">H", n)
        else:
            out += b"\xc6" + struct.pack(">I", n)
        out += raw
    elif isinstance(obj, NdArray):
        _pack({b"__ndarray__": True, b"data": obj.data, b"dtype": obj.dtype, b"shape": obj.shape}, out)
    elif isinstance(obj, (list, tuple)):
        n = len(obj)
        if n < 16:
            out.append(0x90 | n)
        elif n < 1 << 16:
            out += b"\xdc" + struct.pack(">H", n)
        else:
            out += b"\xdd" + struct.pack(">I", n)
        for item in obj:
            _pack(item, out)
    elif isinstance(obj, dict):
        n = len(obj)
        if n < 16:
            out.append(0x80 | n)
        elif n < 1 << 16:
            out += b"\xde" + struct.pack(">H", n)
        else:
            out += b"\xdf" + struct.pack(">I", n)
        for k, v in obj.items():
            _pack(k, out)
            _pack(v, out)
    elif hasattr(obj, "tolist"):  # numpy scalars and arrays, without importing numpy
        _pack(NdArray.from_numpy(obj) if getattr(obj, "ndim", 0) else obj.tolist(), out)
    else:
        raise TypeError(f"cannot send a {type(obj).__name__} over msgpack")


def packb(obj):
    """Encodes `obj` as msgpack bytes."""
    out = bytearray()
    _pack(obj, out)
    return bytes(out)


class _Reader:
    def __init__(self, data):
        self.data = data
        self.pos = 0

    def take(self, n):
        if self.pos + n > len(self.data):
            raise ValueError("truncated msgpack")
        chunk = self.data[self.pos : self.pos + n]
        self.pos += n
        return chunk

    def unpack(self, fmt):
        return struct.unpack(fmt, self.take(struct.calcsize(fmt)))[0]

    def value(self):
        b = self.take(1)[0]
        if b < 0x80:
            return b
        if b >= 0xE0:
            return b - 0x100
        if 0x80 <= b <= 0x8F:
            return self.map(b & 0x0F)
        if 0x90 <= b <= 0x9F:
            return [self.value() for _ in range(b & 0x0F)]
        if 0xA0 <= b <= 0xBF:
            return self.take(b & 0x1F).decode("utf-8")
        simple = {0xC0: None, 0xC2: False, 0xC3: True}
        if b in simple:
            return simple[b]
        fixed = {0xCA: ">f", 0xCB: ">d", 0xCC: ">B", 0xCD: ">H", 0xCE: ">I", 0xCF: ">Q",
                 0xD0: ">b", 0xD1: ">h", 0xD2: ">i", 0xD3: ">q"}
        if b in fixed:
            return self.unpack(fixed[b])
        sizes = {0xC4: ">B", 0xC5: ">H", 0xC6: ">I", 0xD9: ">B", 0xDA: ">H", 0xDB: ">I",
                 0xDC: ">H", 0xDD: ">I", 0xDE: ">H", 0xDF: ">I"}
        if b in sizes:
            n = self.unpack(sizes[b])
            if b in (0xC4, 0xC5, 0xC6):
                return self.take(n)
            if b in (0xD9, 0xDA, 0xDB):
                return self.take(n).decode("utf-8")
            if b in (0xDC, 0xDD):
                return [self.value() for _ in range(n)]
            return self.map(n)
        raise ValueError(f"unsupported msgpack type byte 0x{b:02x}")

    def map(self, n):
        out = {}
        for _ in range(n):
            k = self.value()
            out[k] = self.value()
        if out.get(b"__ndarray__") is True:
            return NdArray(out[b"data"], _text(out[b"dtype"]), out[b"shape"])
        if out.get(b"__npgeneric__") is True:
            return out[b"data"]
        return out


def _text(v):
    return v.decode("utf-8") if isinstance(v, bytes) else v


def unpackb(data):
    """Decodes one msgpack value (n-d array maps become `NdArray`)."""
    return _Reader(data).value()


# --- framing and the serve loop ----------------------------------------------------------------

_out_lock = threading.Lock()


def _read_frame(stream):
    header = stream.read(4)
    if len(header) < 4:
        return None
    (length,) = struct.unpack(">I", header)
    payload = stream.read(length)
    if len(payload) < length:
        return None
    return unpackb(payload)


def _write_frame(obj):
    payload = packb(obj)
    with _out_lock:
        sys.stdout.buffer.write(struct.pack(">I", len(payload)) + payload)
        sys.stdout.buffer.flush()


def _handle(handlers, msg):
    call_id = msg.get("id")
    try:
        handler = handlers.get(msg.get("tool"))
        if handler is None:
            raise ToolFailure(f"unknown tool {msg.get('tool')!r}; this bundle has {sorted(handlers)}")
        result = handler(msg.get("args") or {})
        _write_frame({"id": call_id, "ok": True, "result": result})
    except ToolFailure as e:
        _write_frame({"id": call_id, "ok": False, "error": {"type": e.kind, "message": str(e)}})
    except Exception as e:  # noqa: BLE001 - every failure goes back to the engine
        _write_frame({"id": call_id, "ok": False, "error": {"type": type(e).__name__, "message": str(e)}})


def serve(tools, handlers):
    """Answers `list` with `tools` and runs each `call` on a thread until stdin closes."""
    stdin = sys.stdin.buffer
    while True:
        msg = _read_frame(stdin)
        if msg is None or msg.get("op") == "shutdown":
            return
        if msg.get("op") == "list":
            _write_frame({"tools": tools})
        elif msg.get("op") == "call":
            threading.Thread(target=_handle, args=(handlers, msg), daemon=True).start()
