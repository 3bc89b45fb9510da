"""Hostile mission files, and the claim the loader must keep on every one of them.

`hostile_file(seed, i)` makes the i-th file of a seeded stream: most are the bundled
scenarios (src/auvplan/scenarios/*.yaml) mutated as data (a key deleted, a value of another
type, two values swapped, an out-of-range, non-finite or huge number, an unknown key, a
field the scenario leaves out set to a hostile value, a very long string or list); the rest
are hostile text (an alias bomb, deep nesting, a recursive alias, tags, complex or
non-string keys, non-UTF-8 bytes, UTF-16, truncated or flipped bytes, binary garbage,
roots that are not a mapping, integers of thousands of digits, files over the size limit,
files of too many values). `check_file(path)` states the claim for one file:

- it loads, and its Mission can be built (grid, energy model, pipeline, whale, sensors,
  fresh ground truth, world model and vehicle state, the operator's plan); or
- it raises MissionError, each line of the message starting with the file's path and the
  first naming a field path or a line (or the whole file: empty, not a mapping, too
  large), without Python noise, the message bounded in size;
- in bounded memory: the peak of Python's allocations (tracemalloc) below MEMORY_LIMIT;
- and bounded time: a watchdog turns a file that takes longer than WATCHDOG_S into a
  failure (a hang detector, not a speed requirement).

Anything else is an "other" outcome, and there must be none.

Run it at scale (the figures of docs/reliability.md):

    .venv/bin/python tests/mission_fuzz.py --files 10000 --seed 0

It prints the files generated, loaded and rejected, the other outcomes (each with its case
number, to rerun it alone with --case), the slowest file and the largest peak of memory;
`--cli N` also runs N rejected files through `python -m auvplan.cli run` (exit 2, no
traceback). Exit code 0 when there was no other outcome.
"""

from __future__ import annotations

import argparse
import collections
import copy
import math
import random
import re
import signal
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel

from auvplan.mission.mission import Mission, bundled_scenarios
from auvplan.mission.schema import MissionError, MissionFile, load_mission_file

MEMORY_LIMIT = 200 * 2**20  # bytes: the peak of Python's allocations for one file
WATCHDOG_S = 60  # seconds: a file that takes longer is a failure (a hang, not slowness)
MAX_MESSAGE = 20_000  # characters of one MissionError message

SCENARIOS: dict[str, str] = {
    n: p.read_text(encoding="utf-8") for n, p in bundled_scenarios().items()
}
TREES: dict[str, Any] = {n: yaml.safe_load(t) for n, t in SCENARIOS.items()}
TOP_LEVEL = set(MissionFile.model_fields)
HOLE = "__HOSTILE__"  # where a piece of hostile YAML text goes into a dumped scenario


# ---------------------------------------------------------------------- hostile values
HUGE_INTS = [2**31, 2**63, 2**64 + 1, 10**30, -(10**30), 10**300]
ODD_FLOATS = [math.nan, math.inf, -math.inf, 1e30, -1e30, 1e308, 5e-324, -0.0, 1e-300]
EDGES = [-1, 0, 1, 2, 499, 500, 10_001, 10**6 + 1, 10**9 + 1, 0.5, 0.9999, 1.0, 1.5, -1e6]


def hostile_value(rng: random.Random) -> Any:
    """A value of some type and size a field would not expect."""
    pick = rng.randrange(12)
    if pick == 0:
        return rng.choice(HUGE_INTS)
    if pick == 1:
        return rng.choice(ODD_FLOATS)
    if pick == 2:
        return rng.choice(EDGES)
    if pick == 3:
        return rng.choice([True, False, None, "", "N", "+x", "auto", "yes", "0x10"])
    if pick == 4:
        return "x" * rng.choice([101, 201, 10_001, 100_000])
    if pick == 5:
        return [rng.choice([0, 5, 29, 30, -1])] * rng.choice([0, 1, 2, 4, 10_001])
    if pick == 6:
        return [[rng.randrange(-2, 40) for _ in range(3)] for _ in range(rng.choice([1, 3, 50]))]
    if pick == 7:
        return {"lo": [0, 0, 0], "hi": rng.choice([[29, 29, 29], [499, 499, 499], [2, 2, 2]])}
    if pick == 8:
        return {rng.choice(["kind", "type", "lo", "x", "zoom"]): hostile_value(rng)}
    if pick == 9:
        return rng.uniform(-1e6, 1e6)
    if pick == 10:
        return rng.randrange(-(10**6), 10**6)
    return [hostile_value(rng) for _ in range(rng.randrange(4))]


# ---------------------------------------------------------------------- data mutations
Path_ = tuple[Any, ...]


def node_paths(tree: Any, limit: int = 50_000) -> list[Path_]:
    """The paths (keys and indices) of the nodes below the root, at most `limit` of them
    (a repeated list can make a tree of millions of nodes out of a few shared ones)."""
    out: list[Path_] = []
    stack: list[tuple[Path_, Any]] = [((), tree)]
    while stack and len(out) < limit:
        prefix, node = stack.pop()
        if isinstance(node, dict | list):
            for key, value in node.items() if isinstance(node, dict) else enumerate(node):
                out.append((*prefix, key))
                stack.append(((*prefix, key), value))
    return out[:limit]


def _holder(tree: Any, path: Path_) -> tuple[Any, Any]:
    for key in path[:-1]:
        tree = tree[key]
    return tree, path[-1]


def schema_paths(model: type[BaseModel] = MissionFile, prefix: Path_ = ()) -> list[Path_]:
    """The path of every field of the schema, nested models included (both mission types)."""
    out: list[Path_] = []
    for name, field in model.model_fields.items():
        out.append((*prefix, name))
        for sub in _models(field.annotation):
            out.extend(schema_paths(sub, (*prefix, name)))
    return out


def _models(annotation: Any) -> list[type[BaseModel]]:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    args = getattr(annotation, "__args__", ())
    return [m for a in args if a is not type(None) for m in _models(a)]


SCHEMA_PATHS = schema_paths()


def mutate(tree: dict[str, Any], op: str, where: int, value: Any) -> None:
    """Apply one mutation to a scenario's data, in place. `where` picks the node (modulo
    the number of candidates), `value` is what a replacing operation puts there."""
    paths = node_paths(tree)
    path = paths[where % len(paths)]
    holder, key = _holder(tree, path)
    if op == "delete":
        del holder[key]
    elif op == "replace":
        holder[key] = value
    elif op == "swap":
        other_holder, other_key = _holder(tree, paths[(where * 7919 + 1) % len(paths)])
        a, b = holder[key], other_holder[other_key]
        holder[key], other_holder[other_key] = copy.deepcopy(b), copy.deepcopy(a)
    elif op == "number":
        numbers = [p for p in paths if _is_number(_get(tree, p))]
        h, k = _holder(tree, numbers[where % len(numbers)])
        h[k] = value
    elif op == "set_field":
        _set(tree, SCHEMA_PATHS[where % len(SCHEMA_PATHS)], value)
    elif op == "unknown_key":
        target = holder[key] if isinstance(holder[key], dict) else tree
        target[f"unknown_{where % 97}"] = value
    elif op == "repeat":
        lists = [p for p in paths if isinstance(_get(tree, p), list) and _get(tree, p)]
        h, k = _holder(tree, lists[where % len(lists)]) if lists else (tree, "events")
        items = (h.get(k) if isinstance(h, dict) else h[k]) or [value]
        n = (2, 3, 100, 100, 1_001, 1_001, 10_001, 10)[where % 8]
        h[k] = (items * (n // len(items) + 1))[:n]
    elif op == "tweak":
        numbers = [p for p in paths if _is_number(_get(tree, p))]
        h, k = _holder(tree, numbers[where % len(numbers)])
        h[k] = (h[k] * 2, h[k] + 1, h[k] - 1, -h[k], h[k] * 0.5, 0)[where % 6]
    else:
        raise ValueError(f"unknown mutation {op!r}")


MUTATIONS = ("delete", "replace", "swap", "number", "set_field", "unknown_key", "repeat", "tweak")


def _get(tree: Any, path: Path_) -> Any:
    for key in path:
        tree = tree[key]
    return tree


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _set(tree: dict[str, Any], path: Path_, value: Any) -> None:
    for key in path[:-1]:
        nxt = tree.get(key)
        if not isinstance(nxt, dict):
            nxt = tree[key] = {}
        tree = nxt
    tree[path[-1]] = value


def dump(tree: Any) -> bytes:
    return yaml.safe_dump(tree, sort_keys=False, allow_unicode=True, width=10**9).encode()


# ---------------------------------------------------------------------- hostile text
def alias_bomb(rng: random.Random) -> str:
    width, depth = rng.choice([(9, 9), (10, 6), (2, 40), (100, 3)])
    parts = [f"&a0 [{', '.join(['lol'] * width)}]"]
    parts += [f"&a{i} [{', '.join([f'*a{i - 1}'] * width)}]" for i in range(1, depth)]
    return f"[{', '.join(parts)}]"


def deep(rng: random.Random) -> str:
    n = rng.choice([10, 63, 64, 65, 100, 1000, 100_000])
    if rng.random() < 0.5:
        return "[" * n + "]" * n
    return "{a: " * n + "1" + "}" * n


TEXT_PIECES: dict[str, Callable[[random.Random], str]] = {
    "alias_bomb": alias_bomb,
    "deep_nesting": deep,
    "recursive_alias": lambda r: r.choice(["&r [*r]", "&m {a: *m}", "&s [1, [2, *s]]"]),
    "tag": lambda r: r.choice(
        [
            "!!python/object/apply:os.system ['echo hostile']",
            "!!python/name:os.system",
            "!!binary aGVsbG8=",
            "!!binary '*not base64*'",
            "!foo bar",
            "!!set {a, b}",
            "!!omap [a: 1, b: 2]",
            "!!timestamp 2001-13-01",
            "!!int abc",
            "!!float x",
            "!!bool maybe",
            "!!str 5",
            "!!null x",
            "2001-02-30",
        ]
    ),
    "keys": lambda r: r.choice(
        [
            "{? [a, b] : 1}",
            "{? {a: 1} : 1}",
            "{1: 2}",
            "{on: 1}",
            "{~: 1}",
            "{1.5: x}",
            "{2001-01-01: x}",
            "{a: 1, a: 2}",
            "{<<: {x: 1}, y: 2}",
            "{<<: 5}",
            "{<<: [{a: 1}, {b: 2}]}",
            "{" + "k" * 10_000 + ": 1}",
        ]
    ),
    "long_int": lambda r: r.choice(
        ["1" * 101, "1" * 4301, "1" * 100_000, "1" + ":0" * 50_000, "0x" + "f" * 500, "0b_", "0x_"]
    ),
    "long_string": lambda r: "'" + "x" * r.choice([201, 10_001, 100_000, 900_000]) + "'",
    "many_values": lambda r: "[" + ", ".join(["1"] * r.choice([99_000, 100_001])) + "]",
}


def with_hole(rng: random.Random, piece: str) -> bytes:
    """A scenario with one node (or a new top-level key) replaced by YAML text `piece`."""
    tree = copy.deepcopy(TREES[rng.choice(sorted(TREES))])
    paths = node_paths(tree)
    if rng.random() < 0.2:
        tree["unknown"] = HOLE
    else:
        holder, key = _holder(tree, rng.choice(paths))
        holder[key] = HOLE
    return dump(tree).replace(HOLE.encode(), piece.encode(), 1)


ROOTS = [
    b"",
    b"# only a comment\n",
    b"~\n",
    b"---\n...\n",
    b"- a\n- b\n",
    b"42\n",
    b"3.5\n",
    b"'just a string'\n",
    b"[1, 2]\n",
    b"{}\n",
    b"!!binary aGVsbG8=\n",
    b"true\n",
    b"---\n---\n",
    b"name: x\n---\nname: y\n",
    b"\xef\xbb\xbf",
    b"\x00",
    b"\t\n",
    b"? \n",
    b"*a\n",
    b"&a\n",
]


def raw_case(kind: str, rng: random.Random) -> bytes:
    """Hostile bytes that are not a mutation of the data."""
    text = SCENARIOS[rng.choice(sorted(SCENARIOS))].encode()
    if kind == "root":
        return rng.choice(ROOTS)
    if kind == "garbage":
        return rng.randbytes(rng.choice([1, 16, 256, 4096]))
    if kind == "non_utf8":
        at = rng.randrange(len(text) + 1)
        bad = rng.choice([b"\xff", b"\xfe\xff", b"\xc0\xaf", b"\x80", b"\xed\xa0\x80", b"\xf8"])
        return text[:at] + bad + text[at:]
    if kind == "utf16":
        return text.decode().encode(rng.choice(["utf-16", "utf-16-le", "utf-32"]))
    if kind == "truncate":
        return text[: rng.randrange(len(text))]
    if kind == "flip":
        data = bytearray(text)
        for _ in range(rng.choice([1, 3, 10])):
            data[rng.randrange(len(data))] = rng.randrange(256)
        return bytes(data)
    if kind == "control":
        at = rng.randrange(len(text) + 1)
        return (
            text[:at]
            + rng.choice(["\x00", "\x07", "\x1b", "\ufffe", "\u2028"]).encode()
            + text[at:]
        )
    if kind == "huge_file":
        return b"name: '" + b"x" * (2**20 + rng.randrange(1000)) + b"'\n"
    raise ValueError(f"unknown kind {kind!r}")


RAW_KINDS = ("root", "garbage", "non_utf8", "utf16", "truncate", "flip", "control", "huge_file")
# kind -> weight: most files are data mutations; the slow kinds are rare
KINDS: dict[str, int] = {
    "data": 60,
    **dict.fromkeys(TEXT_PIECES, 2),
    "many_values": 1,
    "huge_file": 1,
    **{k: 2 for k in RAW_KINDS if k != "huge_file"},
}


def data_case(rng: random.Random) -> bytes:
    tree = copy.deepcopy(TREES[rng.choice(sorted(TREES))])
    for _ in range(rng.choice([1, 1, 1, 2, 3])):
        try:
            mutate(tree, rng.choice(MUTATIONS), rng.randrange(10**6), hostile_value(rng))
        except (KeyError, IndexError, TypeError, ZeroDivisionError):
            pass  # the node a mutation picked is gone or not a container: the file stays
    return dump(tree)


def make(kind: str, rng: random.Random) -> bytes:
    """A hostile file of one kind (a key of KINDS), drawn with `rng`."""
    if kind == "data":
        return data_case(rng)
    if kind in TEXT_PIECES:
        return with_hole(rng, TEXT_PIECES[kind](rng))
    return raw_case(kind, rng)


def hostile_file(seed: int, i: int) -> tuple[str, bytes]:
    """The i-th hostile file of the stream `seed`: (its kind, its bytes)."""
    rng = random.Random(f"{seed}:{i}")
    kind = rng.choices(list(KINDS), weights=list(KINDS.values()))[0]
    return kind, make(kind, rng)


# ---------------------------------------------------------------------- the claim
@dataclass
class Outcome:
    kind: str  # "loaded", "rejected" or "other"
    seconds: float
    peak_bytes: int
    detail: str  # the MissionError's message, or what went wrong


_LINE = re.compile(r"(invalid YAML at )?line \d+, column \d+: ")
_WHOLE_FILE = (
    "the mission file is empty",
    "a mission file must be a mapping of fields",
    "the file is larger than",
    "cannot read mission file",
)
_NOISE = ("<class", "Traceback", "errors.pydantic.dev", "ValidationError", "Value error,")


def message_problem(message: str, source: str) -> str | None:
    """What is wrong with a MissionError's message, or None when it keeps the contract."""
    if len(message) > MAX_MESSAGE:
        return f"the message is {len(message):,} characters long"
    lines = message.splitlines()
    if not lines or not all(line.startswith(f"{source}: ") for line in lines):
        return "a line does not start with the file's path"
    noise = [n for n in _NOISE if n in message]
    if noise:
        return f"Python noise in the message: {noise}"
    first = lines[0][len(source) + 2 :]
    if _LINE.match(first) or first.startswith(_WHOLE_FILE):
        return None
    field = re.split(r"[.\[:]", first, maxsplit=1)[0]
    if field in TOP_LEVEL or "Extra inputs are not permitted" in first:
        return None
    return f"the first line names no field nor line: {first[:200]!r}"


def build(spec: MissionFile, source: str) -> None:
    """Build everything a run builds from a mission, to show the loaded file is usable."""
    m = Mission(spec, source)
    _ = (m.grid, m.energy, m.pipeline, m.whale, m.camera, m.sonar, m.charted_obstacles)
    m.new_truth()
    m.new_world_model()
    m.new_vehicle()
    m.operator_plan()


def _timeout(signum: int, frame: Any) -> None:
    raise TimeoutError(f"no answer within {WATCHDOG_S} s")


def check_file(path: Path, memory: bool = True) -> Outcome:
    """Load one file and say whether it kept the claim (see the module's docstring)."""
    if memory:
        tracemalloc.start()
    old = signal.signal(signal.SIGALRM, _timeout)
    signal.alarm(WATCHDOG_S)
    start = time.perf_counter()
    try:
        kind, detail = _load(path)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
        seconds = time.perf_counter() - start
        peak = tracemalloc.get_traced_memory()[1] if memory else 0
        if memory:
            tracemalloc.stop()
    if peak > MEMORY_LIMIT:
        kind, detail = "other", f"peak memory {peak / 2**20:.0f} MiB; {detail[:200]}"
    return Outcome(kind, seconds, peak, detail)


def _load(path: Path) -> tuple[str, str]:
    try:
        spec = load_mission_file(path)
    except MissionError as exc:
        problem = message_problem(str(exc), str(path))
        return ("other", f"{problem}:\n{str(exc)[:2000]}") if problem else ("rejected", str(exc))
    except BaseException as exc:  # the claim is broken: report, do not crash the run
        if isinstance(exc, KeyboardInterrupt):
            raise
        return "other", f"{type(exc).__name__}: {str(exc)[:500]}"
    try:
        build(spec, str(path))
    except Exception as exc:
        return "other", f"loaded, but the Mission cannot be built: {type(exc).__name__}: {exc}"
    return "loaded", spec.name


def cli_run(path: Path) -> subprocess.CompletedProcess[str]:
    """`auvplan run FILE` in a fresh interpreter."""
    return subprocess.run(
        [sys.executable, "-m", "auvplan.cli", "run", str(path)],
        capture_output=True,
        text=True,
        timeout=300,
    )


def cli_problem(proc: subprocess.CompletedProcess[str]) -> str | None:
    """What is wrong with the CLI's answer to a rejected file, or None."""
    out = proc.stdout + proc.stderr
    if proc.returncode != 2:
        return f"exit code {proc.returncode}"
    if "Traceback" in out:
        return "a traceback"
    if not proc.stderr.startswith("auvplan: error: "):
        return f"stderr does not start with the error: {proc.stderr[:200]!r}"
    return None


# ---------------------------------------------------------------------- the long run
def cases(seed: int, n: int, first: int = 0) -> Iterator[tuple[int, str, bytes]]:
    for i in range(first, first + n):
        kind, data = hostile_file(seed, i)
        yield i, kind, data


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--files", type=int, default=1000, help="how many files")
    parser.add_argument("--seed", type=int, default=0, help="the stream of files")
    parser.add_argument("--case", type=int, default=None, help="only this case number")
    parser.add_argument("--cli", type=int, default=20, help="rejected files to run via the CLI")
    parser.add_argument("--keep", type=Path, default=None, help="keep failing files here")
    args = parser.parse_args(argv)
    first, n = (args.case, 1) if args.case is not None else (0, args.files)
    counts: collections.Counter[str] = collections.Counter()
    by_kind: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
    slowest, largest, others, rejected = (0.0, -1), (0, -1), [], []
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="mission-fuzz-") as tmp:
        for i, kind, data in cases(args.seed, n, first):
            path = Path(tmp) / f"{i:06d}-{kind}.yaml"
            path.write_bytes(data)
            out = check_file(path)
            counts[out.kind] += 1
            by_kind[kind][out.kind] += 1
            slowest = max(slowest, (out.seconds, i))
            largest = max(largest, (out.peak_bytes, i))
            if out.kind == "other":
                others.append((i, kind, out.detail))
                if args.keep:
                    args.keep.mkdir(parents=True, exist_ok=True)
                    (args.keep / path.name).write_bytes(data)
            elif out.kind == "rejected" and len(rejected) < args.cli:
                rejected.append(path.with_name(f"cli-{path.name}"))
                rejected[-1].write_bytes(data)
            path.unlink()
            if (i - first + 1) % 1000 == 0:
                print(f"{i - first + 1} files, {counts['other']} other", file=sys.stderr)
        cli_failures = [(p.name, cli_problem(cli_run(p))) for p in rejected]
    cli_failures = [(name, why) for name, why in cli_failures if why]
    _report(args, n, counts, by_kind, slowest, largest, others, rejected, cli_failures, started)
    return 0 if not others and not cli_failures else 1


def _report(
    args: Any,
    n: int,
    counts: Any,
    by_kind: Any,
    slowest: Any,
    largest: Any,
    others: list[Any],
    rejected: list[Any],
    cli_failures: list[Any],
    started: float,
) -> None:
    import resource

    print(f"mission_fuzz: seed {args.seed}, {n} files generated")
    print(f"  loaded (and the Mission built):   {counts['loaded']}")
    print(f"  rejected with MissionError:       {counts['rejected']}")
    print(f"  any other outcome:                {counts['other']}")
    print(f"  max seconds per file:             {slowest[0]:.3f} (case {slowest[1]})")
    print(
        f"  max peak memory per file:         {largest[0] / 2**20:.1f} MiB (case {largest[1]}, "
        "tracemalloc)"
    )
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"  max RSS of the whole run:         {rss:.0f} MiB")
    print(
        f"  CLI sample (exit 2, no traceback): {len(rejected) - len(cli_failures)} of "
        f"{len(rejected)} rejected files"
    )
    print(f"  wall time:                        {time.perf_counter() - started:.0f} s")
    print("  by kind (loaded / rejected / other):")
    for kind in sorted(by_kind):
        c = by_kind[kind]
        print(f"    {kind:16s} {c['loaded']:6d} {c['rejected']:6d} {c['other']:6d}")
    for i, kind, detail in others[:20]:
        print(f"OTHER case {i} ({kind}): {detail[:1000]}")
    for name, why in cli_failures[:20]:
        print(f"CLI {name}: {why}")


if __name__ == "__main__":
    sys.exit(main())
