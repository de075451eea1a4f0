"""Independent CDR check for gap_msgs: encodes and decodes the same values with PyPI rosbags.

Usage: rosbags_check.py CASES.json OUT.json

CASES.json (written by tests/cdr_bytes.rs) is a list of
  {"type": "sensor_msgs/msg/Image", "value": <JSON of the Rust value>, "cdr": "<hex of gap's bytes>"}
plus "interfaces": {type name: .msg text} for the types rosbags' Jazzy store lacks (control_msgs,
gap_msgs, every service type; service and action parts are registered under
pkg/msg/<Name>_<Part>, since rosbags resolves relative names from the type's own directory).

For each case: build the value as a rosbags message, serialize_cdr it and compare with gap's bytes;
deserialize gap's bytes and compare with the value. OUT.json gets rosbags' bytes (hex) per case
for the Rust side to decode. It also compares our copies of the standard .msg files with the
store's definitions. Exit 1 on any mismatch.
"""

import json
import sys

import numpy as np
from rosbags.typesys import Stores, get_typestore, get_types_from_msg
from rosbags.typesys.store import Nodetype

NUMPY = {
    'bool': np.bool_, 'byte': np.uint8, 'char': np.uint8, 'int8': np.int8, 'uint8': np.uint8,
    'int16': np.int16, 'uint16': np.uint16, 'int32': np.int32, 'uint32': np.uint32,
    'int64': np.int64, 'uint64': np.uint64, 'float32': np.float32, 'float64': np.float64,
}


def rb_name(name):
    """Where a type lives in our rosbags typestore."""
    pkg, kind, rest = name.split('/')
    return f'{pkg}/msg/{rest}' if kind in ('srv', 'action') else name


def build(ts, name, value):
    cls = ts.types[name]
    _, fields = ts.fielddefs[name]
    args = {}
    for fname, (ntype, detail) in fields:
        args[fname] = build_field(ts, ntype, detail, value[fname])
    return cls(**args)


def build_field(ts, ntype, detail, v):
    if ntype == Nodetype.BASE:
        return v
    if ntype == Nodetype.NAME:
        return build(ts, detail, v)
    (sub_type, sub_detail), _ = detail
    if sub_type == Nodetype.BASE:
        base = sub_detail[0]
        if base == 'string':
            return list(v)
        return np.array(v, dtype=NUMPY[base])
    return [build_field(ts, sub_type, sub_detail, x) for x in v]


def to_json(ts, name, msg):
    _, fields = ts.fielddefs[name]
    return {f: field_json(ts, nt, d, getattr(msg, f)) for f, (nt, d) in fields}


def field_json(ts, ntype, detail, v):
    if ntype == Nodetype.BASE:
        return v.item() if hasattr(v, 'item') else v
    if ntype == Nodetype.NAME:
        return to_json(ts, detail, v)
    (sub_type, sub_detail), _ = detail
    if sub_type == Nodetype.BASE:
        return [x.item() if hasattr(x, 'item') else x for x in v]
    return [field_json(ts, sub_type, sub_detail, x) for x in v]


def same(a, b):
    if isinstance(a, dict):
        return isinstance(b, dict) and list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, bool) or isinstance(b, bool):
        return bool(a) == bool(b)
    if isinstance(a, float) or isinstance(b, float):
        return float(a) == float(b)
    return a == b


def first_diff(a, b):
    for i, (x, y) in enumerate(zip(a, b)):
        if x != y:
            return i
    return min(len(a), len(b))


def main():
    cases_doc = json.load(open(sys.argv[1]))
    ts = get_typestore(Stores.ROS2_JAZZY)
    failures = []

    # Our copies of the standard definitions against the store's (fields, types, constants).
    for name, text in cases_doc['standard'].items():
        if name not in ts.fielddefs:
            continue
        ours = get_types_from_msg(text, name)[name]
        store = ts.fielddefs[name]
        # rosidl gives a message without fields (ParameterType: constants only) one placeholder
        # member; the text has none.
        if not ours[1] and [f for f, _ in store[1]] == ['structure_needs_at_least_one_member']:
            store = (store[0], [])
        if ours != store:
            failures.append(f'{name}: our .msg differs from the rosbags Jazzy store:\n'
                            f'  ours:  {ours}\n  store: {store}')

    extra = {}
    for name, text in cases_doc['interfaces'].items():
        extra.update(get_types_from_msg(text, rb_name(name)))
    ts.register(extra)

    out = []
    for case in cases_doc['cases']:
        name = rb_name(case['type'])
        ours = bytes.fromhex(case['cdr'])
        try:
            theirs = bytes(ts.serialize_cdr(build(ts, name, case['value']), name))
        except Exception as e:  # noqa: BLE001 - report and go on
            failures.append(f"{case['type']}: rosbags could not build/serialize the value: {e!r}")
            out.append(None)
            continue
        if theirs != ours:
            i = first_diff(theirs, ours)
            failures.append(f"{case['type']}: bytes differ at {i} (ours {len(ours)} B, rosbags {len(theirs)} B):"
                            f'\n  ours:    {ours[max(0, i - 8):i + 16].hex()}\n  rosbags: {theirs[max(0, i - 8):i + 16].hex()}')
        try:
            decoded = to_json(ts, name, ts.deserialize_cdr(ours, name))
            if not same(case['value'], decoded):
                failures.append(f"{case['type']}: rosbags decodes our bytes to a different value")
        except Exception as e:  # noqa: BLE001
            failures.append(f"{case['type']}: rosbags cannot decode our bytes: {e!r}")
        out.append(theirs.hex())
    json.dump(out, open(sys.argv[2], 'w'))
    for f in failures:
        print(f, file=sys.stderr)
    print(f"{len(cases_doc['cases'])} cases, {len(failures)} failures", file=sys.stderr)
    sys.exit(1 if failures else 0)


if __name__ == '__main__':
    main()
