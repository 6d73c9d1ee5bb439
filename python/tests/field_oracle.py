"""Answers ObstacleField queries for tests/tests/python/field.rs, which asks Rust's
`context.field` the same ones and compares.

`field_oracle.py REQUEST ANSWERS`, files (a pipe would fill up while the test waits):
REQUEST {"map": "<the map JSON text the world publishes>", "queries": [[op, arg, ...], ...]},
ANSWERS [answer, ...], one per query: `getattr(field, op)(*args)` as JSON (tuples as lists,
a SegmentClearance as an object, None as null). A non-finite answer is an error, not a NaN
token Rust's JSON reader would refuse.
"""

import dataclasses
import json
import sys

from silent_swarm import ObstacleField, decode_map


def plain(v):
    if dataclasses.is_dataclass(v):
        return {k: plain(x) for k, x in dataclasses.asdict(v).items()}
    if isinstance(v, (tuple, list)):
        return [plain(x) for x in v]
    return v


def main() -> None:
    with open(sys.argv[1]) as f:
        request = json.load(f)
    field = ObstacleField.from_map(decode_map(request["map"]))
    answers = [plain(getattr(field, op)(*args)) for op, *args in request["queries"]]
    with open(sys.argv[2], "w") as f:
        json.dump(answers, f, allow_nan=False)


if __name__ == "__main__":
    main()
