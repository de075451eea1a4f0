# minimal
# The YAML twin of workflow.json (the tests check both load to the same document).
version: 3
meta: {name: minimal, description: the workflow every invalid/ entry is a one-rule mutation of}
nodes:
  work: {type: subgraph, ref: work_sg}
  done: {type: end, status: success}
edges:
- [START, work]
conditional_edges:
  work:
    router_field: exit
    mapping: {ok: done}
subgraphs:
  work_sg:
    skill: generic
    nodes:
      step:
        type: tool
        tool: test.echo
        inputs: {text: hello}
      ok: {type: noop}
    edges:
    - [START, step]
    - [step, ok]
    - [ok, END]
    exit:
      router_field: null
      success_values: [ok]
