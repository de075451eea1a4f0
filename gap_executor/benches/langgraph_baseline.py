#!/usr/bin/env python3
"""LangGraph baseline for the gap executor-overhead benchmark (`benches/executor.rs`).

Builds the same three graph shapes as the Rust bench with LangGraph's `StateGraph` and times
`invoke` (graphs are compiled once, outside the timing):

* ``chain``  - a 1,000-node linear chain of no-op nodes;
* ``fanout`` - a 200-way ``Send`` fan-out whose copies run a no-op node and whose results a
  list reducer collects, then a collect node;
* ``loop``   - 1,000 iterations through a subgraph compiled as a node (inc -> route -> again|stop),
  with a conditional edge from the subgraph node back to itself.

Prints one JSON line per shape: ``{"shape", "per_node_us", "total_ms", "units", "reps"}`` where
``total_ms`` is the median over ``--reps`` timed runs after ``--warmup`` untimed ones, and
``per_node_us`` is ``total / units`` (chain nodes, Send copies, loop iterations).

LangGraph 1.3 defaults ``recursion_limit`` to 10007 super-steps (``LANGGRAPH_DEFAULT_RECURSION_LIMIT``);
older releases used 25, which a 1,000-step chain or loop exceeds. We pass an explicit limit so
the result does not depend on the version or the environment.

Run: ``.deps/venv/bin/python gap_executor/benches/langgraph_baseline.py [--reps N] [--warmup N]``.
"""

from __future__ import annotations

import argparse
import json
import operator
import statistics
import time
from typing import Annotated, TypedDict

from langgraph.graph import END, START, StateGraph
from langgraph.types import Send

CHAIN_NODES = 1000
FANOUT_COPIES = 200
LOOP_ITERATIONS = 1000
# Super-steps per invoke: the chain needs ~1,001, the loop ~1,001 at the top level (the subgraph's
# three inner steps are counted per invocation of the subgraph).
RECURSION_LIMIT = 100_000


class ChainState(TypedDict, total=False):
    x: int


def noop(_state):
    return {}


def build_chain():
    g = StateGraph(ChainState)
    names = [f"n{i:04}" for i in range(CHAIN_NODES)]
    for n in names:
        g.add_node(n, noop)
    g.add_edge(START, names[0])
    for a, b in zip(names, names[1:]):
        g.add_edge(a, b)
    g.add_edge(names[-1], END)
    return g.compile(), {"x": 0}, CHAIN_NODES


class FanState(TypedDict, total=False):
    results: Annotated[list, operator.add]
    collected: int


class WorkState(TypedDict):
    i: int


def fan_out(_state):
    return [Send("work", {"i": 0}) for _ in range(FANOUT_COPIES)]


def work(_state: WorkState):
    # The no-op node: contributes one (null) result to the reducer.
    return {"results": [None]}


def collect(state):
    return {"collected": len(state["results"])}


def build_fanout():
    g = StateGraph(FanState)
    g.add_node("fan", noop)
    g.add_node("work", work)
    g.add_node("collect", collect)
    g.add_edge(START, "fan")
    g.add_conditional_edges("fan", fan_out, ["work"])
    g.add_edge("work", "collect")
    g.add_edge("collect", END)
    return g.compile(), {"results": []}, FANOUT_COPIES


class LoopState(TypedDict, total=False):
    count: int
    limit: int
    exit: str


def inc(state):
    return {"count": state["count"] + 1}


def route(state):
    return "stop" if state["count"] >= state["limit"] else "again"


def build_loop():
    sub = StateGraph(LoopState)
    sub.add_node("inc", inc)
    sub.add_node("again", lambda _s: {"exit": "again"})
    sub.add_node("stop", lambda _s: {"exit": "stop"})
    sub.add_edge(START, "inc")
    sub.add_conditional_edges("inc", route, {"again": "again", "stop": "stop"})
    sub.add_edge("again", END)
    sub.add_edge("stop", END)
    step = sub.compile()

    top = StateGraph(LoopState)
    top.add_node("step", step)
    top.add_node("done", noop)
    top.add_edge(START, "step")
    top.add_conditional_edges("step", lambda s: s["exit"], {"again": "step", "stop": "done"})
    top.add_edge("done", END)
    return top.compile(), {"count": 0, "limit": LOOP_ITERATIONS}, LOOP_ITERATIONS


def check(shape: str, out) -> None:
    if shape == "fanout" and out.get("collected") != FANOUT_COPIES:
        raise SystemExit(f"fanout collected {out.get('collected')} results, expected {FANOUT_COPIES}")
    if shape == "loop" and out.get("count") != LOOP_ITERATIONS:
        raise SystemExit(f"loop ended at count {out.get('count')}, expected {LOOP_ITERATIONS}")


def bench(shape: str, build, reps: int, warmup: int) -> dict:
    graph, inputs, units = build()
    config = {"recursion_limit": RECURSION_LIMIT}
    for _ in range(warmup):
        check(shape, graph.invoke(dict(inputs), config))
    times = []
    for _ in range(reps):
        started = time.perf_counter()
        out = graph.invoke(dict(inputs), config)
        times.append(time.perf_counter() - started)
        check(shape, out)
    total = statistics.median(times)
    return {"shape": shape, "per_node_us": total / units * 1e6, "total_ms": total * 1e3, "units": units, "reps": reps}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--reps", type=int, default=7)
    p.add_argument("--warmup", type=int, default=2)
    p.add_argument("--shape", choices=["chain", "fanout", "loop"], action="append")
    args = p.parse_args()
    builders = {"chain": build_chain, "fanout": build_fanout, "loop": build_loop}
    for shape in args.shape or list(builders):
        print(json.dumps(bench(shape, builders[shape], args.reps, args.warmup)), flush=True)


if __name__ == "__main__":
    main()
