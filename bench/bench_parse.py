"""Benchmark: parse + evaluate a generated 1,000-line .cg script.

The script mixes what real models do: params, arithmetic on vectors, function
definitions with recursion, lambdas, list comprehensions, let, builtin calls (math in
degrees, len/sum/norm/concat) and assertions. The peer measured in the same run is
CPython compiling and executing the same program written in Python (the floor for a
tree-walking interpreter written in Python); ratio = cgdsl / CPython.

Run: .venv/bin/python bench/bench_parse.py [LINES]
"""

from __future__ import annotations

import math
import sys

from timing import best_time

from cgdsl.eval.evaluator import Interpreter
from cgdsl.grammar.parser import parse


def generate(lines: int) -> tuple[str, str]:
    """The same program as .cg source and as Python source, ``lines`` lines each."""
    cg = ["param base = 2;", "function fact(n) = n <= 1 ? 1 : n * fact(n - 1);"]
    py = [
        "import math",
        "def sind(d): return math.sin(math.radians(d))",
        "def cosd(d): return math.cos(math.radians(d))",
        "base = 2.0",
        "def fact(n): return 1 if n <= 1 else n * fact(n - 1)",
    ]
    i = 0
    while len(cg) < lines:
        k = i % 5
        if k == 0:
            cg.append(f"v{i} = [base * {i}, sin({i}) + cos({i}), {i} / 7];")
            py.append(f"v{i} = [base * {i}, sind({i}) + cosd({i}), {i} / 7]")
        elif k == 1:
            cg.append(f"f{i} = (a, b) -> a * b + {i};")
            py.append(f"f{i} = lambda a, b: a * b + {i}")
        elif k == 2:
            cg.append(f"c{i} = [for (j = [0 : 9]) if (j % 2 == 0) f{i - 1}(j, base)];")
            py.append(f"c{i} = [f{i - 1}(j, base) for j in range(10) if j % 2 == 0]")
        elif k == 3:
            cg.append(f"s{i} = let (t = sum(c{i - 1}), n = len(c{i - 1})) t / n + fact(6);")
            py.append(f"s{i} = (lambda t, n: t / n + fact(6))(sum(c{i - 1}), len(c{i - 1}))")
        else:
            cg.append(f"assert(s{i - 1} > 0 && norm(v{i - 4}) >= 0, \"line {i}\");")
            py.append(f"assert s{i - 1} > 0 and math.hypot(*v{i - 4}) >= 0, 'line {i}'")
        i += 1
    return "\n".join(cg) + "\n", "\n".join(py) + "\n"


#: Runs per figure (the best is reported).
REPEATS = 5


def main() -> None:
    lines = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
    cg_src, py_src = generate(lines)
    parse(cg_src, "bench.cg")  # build the LALR tables once (cached for a process)

    t_parse = best_time(lambda: parse(cg_src, "bench.cg"), REPEATS)
    t_total = best_time(lambda: Interpreter().run_source(cg_src, "bench.cg"), REPEATS)
    t_py_compile = best_time(lambda: compile(py_src, "bench.py", "exec"), REPEATS)
    t_py_total = best_time(
        lambda: exec(compile(py_src, "bench.py", "exec"), {"math": math}), REPEATS
    )
    stats = Interpreter().run_source(cg_src, "bench.cg").stats

    print(f"generated script: {lines} lines, {len(cg_src):,} bytes; "
          f"{stats['steps']:,} evaluation steps, {stats['calls']:,} calls")
    print(f"{'':22s}{'seconds':>10s}{'lines/s':>12s}")
    print(f"{'cgdsl parse':22s}{t_parse:10.4f}{lines / t_parse:12,.0f}")
    print(f"{'cgdsl parse+evaluate':22s}{t_total:10.4f}{lines / t_total:12,.0f}")
    print(f"{'CPython compile':22s}{t_py_compile:10.4f}{lines / t_py_compile:12,.0f}")
    print(f"{'CPython compile+exec':22s}{t_py_total:10.4f}{lines / t_py_total:12,.0f}")
    print(f"ratio parse+evaluate / CPython compile+exec: {t_total / t_py_total:.1f}x")


if __name__ == "__main__":
    main()
