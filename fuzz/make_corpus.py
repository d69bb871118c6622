#!/usr/bin/env python3
"""Writes the committed seed corpus of the fuzz targets, fuzz/corpus/TARGET/ (a few small
files each; run from anywhere: python3 fuzz/make_corpus.py).

- read_mdp: MDP files, from the smallest valid one to one with every optional field, and a
  few that break one rule each.
- read_demo: the fixture's index byte (see fuzz_targets/read_demo.rs) and a CSV or JSON
  demonstration.
- core_constructors, core_pipeline: the inputs are decoded by `arbitrary`, so any bytes are
  an input; seeded pseudo-random bytes of a few lengths.

The inputs of what fuzzing found are kept beside these as regression seeds, `found-*`,
copied from fuzz/artifacts/TARGET; this script leaves them alone.
"""

import json
import os
import random

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "corpus")


def write(target, name, data):
    folder = os.path.join(ROOT, target)
    os.makedirs(folder, exist_ok=True)
    if isinstance(data, str):
        data = data.encode("utf-8")
    with open(os.path.join(folder, name), "wb") as f:
        f.write(data)


def mdp(num_states, actions, lists, **extra):
    m = {"format": "active-irl/mdp-v1", "gamma": 0.9, "actions": actions,
         "num_states": num_states, "transitions": lists}
    m.update(extra)
    return json.dumps(m)


def mdp_seeds():
    write("read_mdp", "one-state", mdp(1, ["stay"], [[[[0, 1.0]]]]))
    grid = [[[[min(x + 2, 3) if x < 2 else x, 0.9], [x, 0.1]], [[x, 1.0]]] for x in range(4)]
    write("read_mdp", "grid-2x2", mdp(
        4, ["N", "stay"], grid, reward=[0, 0, 0, 1], grid={"width": 2, "height": 2},
        state_names=["a", "b", "c", "d"]))
    write("read_mdp", "state-action-reward", mdp(
        2, ["l", "r"], [[[[0, 1]], [[1, 1]]], [[[0, 1]], [[1, 0.25], [1, 0.75]]]],
        reward=[[0.5, -1e-3], [2.5e3, 0]], features=[[1, 0], [0, 1]]))
    write("read_mdp", "unnormalised", mdp(
        2, ["a"], [[[[1, 0.3333333], [0, 0.6666667]]], [[[1, 1.0000001]]]], gamma=0.0))
    write("read_mdp", "bad-gamma", mdp(1, ["a"], [[[[0, 1]]]]).replace('"gamma": 0.9', '"gamma": 1'))
    write("read_mdp", "duplicate-key", '{"format": "active-irl/mdp-v1", "format": "x"}')


def demo_seeds():
    write("read_demo", "csv-names", b"\x00state,action\n0,N\n3,W\n1,2\n")
    write("read_demo", "json-index-names", b"\x01" + json.dumps(
        {"format": "active-irl/demo-v1",
         "pairs": [{"state": 0, "action": "1"}, {"state": 2, "action": 1}]}).encode())
    write("read_demo", "csv-odd-names", "\x02\ufeffstate, action\r\n1, \u00e9t\u00e9\n0,4\n\n")
    write("read_demo", "csv-large-state", b"\x03state,action\n299,x\n0,0\n")


def byte_seeds(target, count, rng):
    for i, n in enumerate([24, 64, 160, 400][:count]):
        write(target, f"random-{i}", bytes(rng.getrandbits(8) for _ in range(n)))


def main():
    mdp_seeds()
    demo_seeds()
    rng = random.Random(20090907)
    byte_seeds("core_constructors", 4, rng)
    byte_seeds("core_pipeline", 4, rng)


if __name__ == "__main__":
    main()
