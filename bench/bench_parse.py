"""Benchmark: parse + evaluate a generated 1,000-line .cg script.

The script mixes what real models do: params, arithmetic on vectors, function
definitions with recursion, lambdas, list comprehensions, let, builtin calls (math in
degrees, len/sum/norm/concat) and assertions. The peer measured in the same run is
CPython compiling and executing the same program written in Python (the floor for a
tree-walking interpreter written in Python); ratio = cgdsl / CPython. The parser's own
peer is the reference path (lark's LALR parser and the tree transformer,
``parse_with_lark``) on the same text: "lark/fast" is how many times faster the
hand-written parser is.

CPU columns (this process's CPU time, best of N) are the figures to compare on a shared
machine; wall columns are shown for reference.

Run: .venv/bin/python bench/bench_parse.py [LINES...]   (default: 1000 10000)
"""

from __future__ import annotations

import math
import sys
import time

from timing import best_time

from cgdsl.eval.evaluator import Interpreter
from cgdsl.grammar.parser import parse, parse_with_lark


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


def best_cpu(fn, repeat: int) -> float:
    """The least CPU time (this process) of ``repeat`` calls: steadier than wall time on a
    shared machine."""
    out = float("inf")
    for _ in range(repeat):
        c0 = time.process_time()
        fn()
        out = min(out, time.process_time() - c0)
    return out


def measure(lines: int) -> tuple[float, float, float, float, dict]:
    """(parse, parse+evaluate, CPython compile, CPython compile+exec) seconds, stats
    (with the CPU times: ``cpu`` parse+evaluate, ``parse_cpu``, ``lark_cpu``)."""
    cg_src, py_src = generate(lines)
    parse_with_lark(cg_src, "bench.cg")  # first use loads the LALR tables
    repeats = REPEATS if lines <= 2000 else 2
    t_parse = best_time(lambda: parse(cg_src, "bench.cg"), repeats)
    t_total = best_time(lambda: Interpreter().run_source(cg_src, "bench.cg"), repeats)
    t_py_compile = best_time(lambda: compile(py_src, "bench.py", "exec"), repeats)
    t_py_total = best_time(
        lambda: exec(compile(py_src, "bench.py", "exec"), {"math": math}), repeats
    )
    stats = Interpreter().run_source(cg_src, "bench.cg").stats
    stats["cpu"] = best_cpu(lambda: Interpreter().run_source(cg_src, "bench.cg"), repeats)
    stats["parse_cpu"] = best_cpu(lambda: parse(cg_src, "bench.cg"), repeats)
    stats["lark_cpu"] = best_cpu(lambda: parse_with_lark(cg_src, "bench.cg"), 2)
    return t_parse, t_total, t_py_compile, t_py_total, stats


def main() -> None:
    sizes = [int(a) for a in sys.argv[1:]] or [1000, 10000]
    print(f"best of {REPEATS} (2 above 2,000 lines); the machine may be shared")
    print(f"{'lines':>7s} {'parse s':>9s} {'parse+eval s':>13s} {'(cpu s)':>9s} "
          f"{'CPython s':>10s} {'ratio':>7s} {'lines/s':>9s} {'parse cpu':>10s} "
          f"{'lark cpu':>9s} {'lark/fast':>9s}")
    totals: dict[int, float] = {}
    cpus: dict[int, float] = {}
    for lines in sizes:
        t_parse, t_total, _, t_py_total, stats = measure(lines)
        totals[lines], cpus[lines] = t_total, stats["cpu"]
        print(f"{lines:7d} {t_parse:9.4f} {t_total:13.4f} {stats['cpu']:9.4f} "
              f"{t_py_total:10.4f} {t_total / t_py_total:7.1f} {lines / t_total:9,.0f} "
              f"{stats['parse_cpu']:10.4f} {stats['lark_cpu']:9.4f} "
              f"{stats['lark_cpu'] / stats['parse_cpu']:9.1f}")
    for lines in sizes[1:]:
        print(f"linearity: {lines:,} lines take {totals[lines] / totals[sizes[0]]:.1f}x the "
              f"{sizes[0]:,}-line time, {cpus[lines] / cpus[sizes[0]]:.1f}x its CPU time "
              f"({lines / sizes[0]:.0f}x the lines)")
    print("ratio = cgdsl parse+evaluate / CPython compile+exec of the same program; "
          "lark/fast = reference parser CPU / parse CPU")


if __name__ == "__main__":
    main()
