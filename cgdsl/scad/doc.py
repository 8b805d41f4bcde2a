"""Layout of emitted .cg expressions: short ones on one line, long calls broken per argument.

A tiny document model (text with a precedence, calls, lists, ``let``) rendered to a width.
Pure text; imports nothing of cgdsl but the standard library.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["D", "T", "CallD", "ListD", "LetD", "CompD", "render", "WIDTH",
           "ATOM", "POSTFIX"]

WIDTH = 92
ATOM = 11
POSTFIX = 10


class D:
    prec: int = ATOM

    def flat(self) -> str:
        raise NotImplementedError

    def lines(self, indent: int) -> str:
        return self.flat()

    def name_led(self) -> bool:
        return False


@dataclass
class T(D):
    """Literal text of a given precedence (see cgdsl.scad.emit for the levels)."""

    text: str
    prec: int = ATOM
    led: bool = False

    def flat(self) -> str:
        return self.text

    def name_led(self) -> bool:
        return self.led


def _fits(text: str, indent: int) -> bool:
    return "\n" not in text and indent + len(text) <= WIDTH


@dataclass
class CallD(D):
    """``head(args)``, or the transform chain ``head(args) child``."""

    head: str
    args: list[tuple[str | None, D]] = field(default_factory=list)
    child: D | None = None
    prec: int = POSTFIX

    def name_led(self) -> bool:
        return True

    def _arg(self, name: str | None, d: D, indent: int) -> str:
        body = d.lines(indent)
        return f"{name} = {body}" if name else body

    def flat(self) -> str:
        inner = ", ".join(f"{n} = {d.flat()}" if n else d.flat() for n, d in self.args)
        head = f"{self.head}({inner})"
        if self.child is not None:
            return f"{head} {self.child.flat()}"
        return head

    def lines(self, indent: int) -> str:
        text = self.flat()
        if _fits(text, indent):
            return text
        inner = ", ".join(f"{n} = {d.flat()}" if n else d.flat() for n, d in self.args)
        head = f"{self.head}({inner})"
        if not _fits(head, indent):
            pad = " " * (indent + 4)
            parts = [pad + self._arg(n, d, indent + 4) for n, d in self.args]
            head = f"{self.head}(\n" + ",\n".join(parts) + "\n" + " " * indent + ")"
        if self.child is None:
            return head
        child = self.child.lines(indent + 4)
        return f"{head}\n{' ' * (indent + 4)}{child}"


@dataclass
class ListD(D):
    items: list[D]

    def flat(self) -> str:
        return "[" + ", ".join(i.flat() for i in self.items) + "]"

    def lines(self, indent: int) -> str:
        text = self.flat()
        if _fits(text, indent):
            return text
        pad = " " * (indent + 4)
        return ("[\n" + ",\n".join(pad + i.lines(indent + 4) for i in self.items) + "\n"
                + " " * indent + "]")


@dataclass
class CompD(D):
    """``[clauses element]`` of a list comprehension."""

    clauses: list[str]
    element: D

    def flat(self) -> str:
        return "[" + " ".join(self.clauses + [self.element.flat()]) + "]"

    def lines(self, indent: int) -> str:
        text = self.flat()
        if _fits(text, indent):
            return text
        head = " ".join(self.clauses)
        return (f"[{head}\n" + " " * (indent + 4) + self.element.lines(indent + 4) + "\n"
                + " " * indent + "]")


@dataclass
class LetD(D):
    bindings: list[tuple[str, D]]
    body: D
    prec: int = 0

    def flat(self) -> str:
        inner = ", ".join(f"{n} = {d.flat()}" for n, d in self.bindings)
        return f"let ({inner}) {self.body.flat()}"

    def lines(self, indent: int) -> str:
        text = self.flat()
        if _fits(text, indent):
            return text
        pad = " " * (indent + 5)
        inner = (",\n" + pad).join(f"{n} = {d.lines(indent + 5 + len(n) + 3)}"
                                   for n, d in self.bindings)
        return f"let ({inner})\n{' ' * indent}{self.body.lines(indent)}"


def render(d: D, indent: int = 0) -> str:
    return d.lines(indent)
