"""A tokenizer and recursive-descent parser of OpenSCAD's language (2021.01).

Independent of cgdsl's own grammar: it follows OpenSCAD's parser.y (statements, module
instantiations with modifiers, ``if``/``else``, ``use <...>``/``include <...>``, the
expression precedence ``?: || && ==/!= </<=/>/>= +/- * / % unary ^ call``, ranges, list
comprehensions with ``for``/``if``/``else``/``let``/``each``, function literals,
``let``/``echo``/``assert`` expressions). Syntax errors are :class:`TranslateError` with
``FILE:LINE:COL``. Must not import lark, cgdsl.grammar, cgdsl.eval or cgdsl.kernel.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from cgdsl.errors import Span
from cgdsl.scad import syntax as s
from cgdsl.scad.syntax import TranslateError

__all__ = ["parse_scad", "tokenize"]

KEYWORDS = {"module", "function", "if", "else", "for", "let", "each", "true", "false",
            "undef", "use", "include", "assert", "echo"}


@dataclass(frozen=True)
class Token:
    kind: str  # "num" | "str" | "id" | "kw" | "op" | "path" | "eof"
    text: str
    value: object
    line: int
    col: int
    end_line: int
    end_col: int


_NUMBER = re.compile(r"(\d+\.\d*|\.\d+|\d+)([eE][+-]?\d+)?")
_IDENT = re.compile(r"\$?[A-Za-z_0-9]+")
_OPS = ("<=", ">=", "==", "!=", "&&", "||", "+", "-", "*", "/", "%", "^", "!", "?", ":", ";",
        ",", "(", ")", "[", "]", "{", "}", "=", ".", "<", ">", "#")
_ESCAPES = {"n": "\n", "t": "\t", "r": "\r", "\\": "\\", '"': '"', "'": "'"}


def tokenize(text: str, file: str) -> list[Token]:
    """The tokens of ``text`` (comments dropped), ending with an ``eof`` token."""
    tokens: list[Token] = []
    i, line, col = 0, 1, 1
    n = len(text)

    def error(msg: str, ln: int, cl: int) -> TranslateError:
        return TranslateError(msg, Span(file, ln, cl, ln, cl + 1))

    def advance(upto: int) -> None:
        nonlocal i, line, col
        chunk = text[i:upto]
        nl = chunk.count("\n")
        if nl:
            line += nl
            col = len(chunk) - chunk.rfind("\n")
        else:
            col += len(chunk)
        i = upto

    while i < n:
        c = text[i]
        if c in " \t\r\n\f\v":
            advance(i + 1)
            continue
        if text.startswith("//", i):
            j = text.find("\n", i)
            advance(n if j < 0 else j)
            continue
        if text.startswith("/*", i):
            j = text.find("*/", i + 2)
            if j < 0:
                raise error("unterminated comment /* ... */", line, col)
            advance(j + 2)
            continue
        start_line, start_col = line, col
        if c == '"':
            j = i + 1
            out: list[str] = []
            while True:
                if j >= n:
                    raise error("unterminated string", start_line, start_col)
                ch = text[j]
                if ch == '"':
                    break
                if ch == "\\" and j + 1 < n:
                    nxt = text[j + 1]
                    if nxt in _ESCAPES:
                        out.append(_ESCAPES[nxt])
                        j += 2
                        continue
                    if nxt == "x" and re.match(r"[0-7][0-9A-Fa-f]", text[j + 2:j + 4]):
                        out.append(chr(int(text[j + 2:j + 4], 16)))
                        j += 4
                        continue
                    if nxt in "uU":
                        size = 4 if nxt == "u" else 6
                        digits = text[j + 2:j + 2 + size]
                        if re.fullmatch(r"[0-9A-Fa-f]+", digits or "x"):
                            out.append(chr(int(digits, 16)))
                            j += 2 + size
                            continue
                    out.append("\\")  # OpenSCAD keeps an unknown escape's backslash
                    j += 1
                    continue
                out.append(ch)
                j += 1
            raw = text[i:j + 1]
            advance(j + 1)
            tokens.append(Token("str", raw, "".join(out), start_line, start_col, line, col))
            continue
        m = _NUMBER.match(text, i)
        if m and (c.isdigit() or (c == "." and i + 1 < n and text[i + 1].isdigit())):
            # an identifier may start with digits in OpenSCAD (`2d_part`)
            ident = _IDENT.match(text, i)
            if ident and ident.end() > m.end() and not m.group(0).count("."):
                word = ident.group(0)
                advance(ident.end())
                tokens.append(Token("id", word, word, start_line, start_col, line, col))
                continue
            advance(m.end())
            tokens.append(Token("num", m.group(0), float(m.group(0)), start_line, start_col,
                                line, col))
            continue
        m = _IDENT.match(text, i)
        if m:
            word = m.group(0)
            advance(m.end())
            kind = "kw" if word in KEYWORDS else "id"
            tokens.append(Token(kind, word, word, start_line, start_col, line, col))
            if word in ("use", "include"):
                k = i
                while k < n and text[k] in " \t\r\n":
                    k += 1
                if k < n and text[k] == "<":
                    end = text.find(">", k)
                    if end < 0:
                        raise error(f"`{word} <` without a closing `>`", line, col)
                    advance(k)
                    pl, pc = line, col
                    path = text[k + 1:end]
                    advance(end + 1)
                    tokens.append(Token("path", path, path, pl, pc, line, col))
            continue
        for op in _OPS:
            if text.startswith(op, i):
                advance(i + len(op))
                tokens.append(Token("op", op, op, start_line, start_col, line, col))
                break
        else:
            raise error(f"unexpected character {c!r}", line, col)
    tokens.append(Token("eof", "", None, line, col, line, col))
    return tokens


class _Parser:
    def __init__(self, tokens: list[Token], file: str):
        self.toks = tokens
        self.pos = 0
        self.file = file

    # -- helpers
    @property
    def tok(self) -> Token:
        return self.toks[self.pos]

    def peek(self, k: int = 1) -> Token:
        return self.toks[min(self.pos + k, len(self.toks) - 1)]

    def span(self, t: Token | None = None) -> Span:
        t = t or self.tok
        return Span(self.file, t.line, t.col, t.end_line, t.end_col)

    def at(self, text: str) -> bool:
        return self.tok.kind in ("op", "kw") and self.tok.text == text

    def take(self) -> Token:
        t = self.tok
        self.pos += 1
        return t

    def accept(self, text: str) -> bool:
        if self.at(text):
            self.pos += 1
            return True
        return False

    def expect(self, text: str) -> Token:
        if not self.at(text):
            found = self.tok.text or "end of file"
            raise TranslateError(f"syntax error: expected `{text}`, found `{found}`",
                                 self.span())
        return self.take()

    def ident(self) -> Token:
        if self.tok.kind != "id" and not (self.tok.kind == "kw" and self.tok.text in
                                          ("for", "let", "each", "assert", "echo")):
            found = self.tok.text or "end of file"
            raise TranslateError(f"syntax error: expected a name, found `{found}`",
                                 self.span())
        return self.take()

    # -- statements
    def program(self) -> tuple[s.Stmt, ...]:
        out: list[s.Stmt] = []
        while self.tok.kind != "eof":
            st = self.statement()
            if st is not None:
                out.append(st)
        return tuple(out)

    def statement(self) -> s.Stmt | None:
        t = self.tok
        sp = self.span()
        if self.accept(";"):
            return None
        if self.at("{"):
            self.take()
            body = self.statements_until("}")
            return s.Block(sp, body)
        if t.kind == "kw" and t.text == "module":
            self.take()
            name = self.ident().text
            self.expect("(")
            params = self.params()
            body = self.child()
            return s.ModuleDef(sp, name, params, body)
        if t.kind == "kw" and t.text == "function":
            self.take()
            name = self.ident().text
            self.expect("(")
            params = self.params()
            self.expect("=")
            body = self.expr()
            self.expect(";")
            return s.FunctionDef(sp, name, params, body)
        if t.kind == "kw" and t.text in ("use", "include"):
            self.take()
            if self.tok.kind != "path":
                raise TranslateError(f"syntax error: `{t.text}` needs <file>", self.span())
            path = self.take().text
            return s.UseStmt(sp, t.text, path)
        if t.kind == "id" and self.peek().kind == "op" and self.peek().text == "=":
            self.take()
            self.take()
            value = self.expr()
            self.expect(";")
            return s.Assign(sp, t.text, value)
        return self.instantiation()

    def statements_until(self, close: str) -> tuple[s.Stmt, ...]:
        out: list[s.Stmt] = []
        while not self.at(close):
            if self.tok.kind == "eof":
                raise TranslateError(f"syntax error: missing `{close}`", self.span())
            st = self.statement()
            if st is not None:
                out.append(st)
        self.take()
        return tuple(out)

    def child(self) -> tuple[s.Stmt, ...]:
        if self.accept(";"):
            return ()
        if self.at("{"):
            self.take()
            return self.statements_until("}")
        st = self.instantiation()
        return (st,)

    def instantiation(self) -> s.Stmt:
        mods = ""
        while self.tok.kind == "op" and self.tok.text in ("#", "%", "!", "*"):
            mods += self.take().text
        sp = self.span()
        if self.at("if"):
            self.take()
            self.expect("(")
            cond = self.expr()
            self.expect(")")
            then = self.child()
            other = None
            if self.accept("else"):
                other = self.child()
            return s.IfStmt(sp, cond, then, other, mods)
        if self.at("{") and mods:
            self.take()
            return s.Instance(sp, "union", (), self.statements_until("}"), mods, True)
        name_tok = self.ident()
        self.expect("(")
        args = self.arguments(")")
        has_block = self.at("{")
        children = self.child()
        return s.Instance(sp, name_tok.text, args, children, mods, has_block)

    def params(self) -> tuple[s.Param, ...]:
        out: list[s.Param] = []
        while not self.at(")"):
            sp = self.span()
            name = self.ident().text
            default = self.expr() if self.accept("=") else None
            out.append(s.Param(name, default, sp))
            if not self.accept(","):
                break
        self.expect(")")
        return tuple(out)

    def arguments(self, close: str) -> tuple[s.Arg, ...]:
        out: list[s.Arg] = []
        while not self.at(close):
            sp = self.span()
            name = None
            if (self.tok.kind == "id" or (self.tok.kind == "kw" and self.tok.text in
                                          ("each", "let", "for", "echo", "assert"))) \
                    and self.peek().kind == "op" and self.peek().text == "=":
                name = self.take().text
                self.take()
            out.append(s.Arg(name, self.expr(), sp))
            if not self.accept(","):
                break
        self.expect(close)
        return tuple(out)

    # -- expressions
    def expr(self) -> s.Expr:
        t = self.tok
        sp = self.span()
        if t.kind == "kw" and t.text == "function" and self.peek().text == "(":
            self.take()
            self.take()
            params = self.params()
            return s.FuncLit(sp, params, self.expr())
        if t.kind == "kw" and t.text == "let":
            self.take()
            self.expect("(")
            bindings = self.arguments(")")
            return s.LetE(sp, bindings, self.expr())
        if t.kind == "kw" and t.text in ("echo", "assert"):
            self.take()
            self.expect("(")
            args = self.arguments(")")
            body = None if self._expr_end() else self.expr()
            cls = s.EchoE if t.text == "echo" else s.AssertE
            return cls(sp, args, body)
        cond = self.logic_or()
        if self.accept("?"):
            then = self.expr()
            self.expect(":")
            other = self.expr()
            return s.Cond(sp, cond, then, other)
        return cond

    def _expr_end(self) -> bool:
        return self.tok.kind == "eof" or (self.tok.kind == "op" and self.tok.text in
                                          (")", "]", "}", ",", ";", ":"))

    def _binary(self, ops: tuple[str, ...], sub: str) -> s.Expr:
        parse = getattr(self, sub)
        left = parse()
        while self.tok.kind == "op" and self.tok.text in ops:
            sp = self.span()
            op = self.take().text
            left = s.BinOp(sp, op, left, parse())
        return left

    def logic_or(self) -> s.Expr:
        return self._binary(("||",), "logic_and")

    def logic_and(self) -> s.Expr:
        return self._binary(("&&",), "equality")

    def equality(self) -> s.Expr:
        return self._binary(("==", "!="), "comparison")

    def comparison(self) -> s.Expr:
        return self._binary(("<", "<=", ">", ">="), "addition")

    def addition(self) -> s.Expr:
        return self._binary(("+", "-"), "multiplication")

    def multiplication(self) -> s.Expr:
        return self._binary(("*", "/", "%"), "unary")

    def unary(self) -> s.Expr:
        if self.tok.kind == "op" and self.tok.text in ("-", "+", "!"):
            sp = self.span()
            op = self.take().text
            return s.Unary(sp, op, self.unary())
        return self.exponent()

    def exponent(self) -> s.Expr:
        base = self.call()
        if self.at("^"):
            sp = self.span()
            self.take()
            return s.BinOp(sp, "^", base, self.unary())
        return base

    def call(self) -> s.Expr:
        e = self.primary()
        while True:
            sp = self.span()
            if self.accept("("):
                e = s.Call(e.span, e, self.arguments(")"))
            elif self.accept("["):
                idx = self.expr()
                self.expect("]")
                e = s.Index(sp, e, idx)
            elif self.accept("."):
                e = s.Member(sp, e, self.ident().text)
            else:
                return e

    def primary(self) -> s.Expr:
        t = self.tok
        sp = self.span()
        if t.kind == "num":
            self.take()
            return s.Num(sp, float(t.value))  # type: ignore[arg-type]
        if t.kind == "str":
            self.take()
            return s.Str(sp, str(t.value))
        if t.kind == "kw" and t.text in ("true", "false", "undef"):
            self.take()
            return s.Const(sp, t.text)
        if t.kind == "id":
            self.take()
            return s.Var(sp, t.text)
        if self.accept("("):
            e = self.expr()
            self.expect(")")
            return e
        if self.accept("["):
            return self.vector(sp)
        found = t.text or "end of file"
        raise TranslateError(f"syntax error: unexpected `{found}`", sp)

    def vector(self, sp: Span) -> s.Expr:
        if self.accept("]"):
            return s.Vector(sp, ())
        first = self.element()
        if not isinstance(first, (s.CompFor, s.CompIf, s.CompLet, s.CompEach)) \
                and self.accept(":"):
            second = self.expr()
            if self.accept(":"):
                third = self.expr()
                self.expect("]")
                return s.RangeE(sp, first, second, third)
            self.expect("]")
            return s.RangeE(sp, first, None, second)
        items = [first]
        while self.accept(","):
            if self.at("]"):
                break
            items.append(self.element())
        self.expect("]")
        return s.Vector(sp, tuple(items))

    def element(self) -> s.Expr:
        t = self.tok
        sp = self.span()
        if t.kind == "kw" and t.text == "let":
            self.take()
            self.expect("(")
            bindings = self.arguments(")")
            return s.CompLet(sp, bindings, self.element())
        if t.kind == "kw" and t.text == "each":
            self.take()
            return s.CompEach(sp, self.element())
        if t.kind == "kw" and t.text == "for":
            self.take()
            self.expect("(")
            bindings: list[s.Arg] = []
            c_style = False
            while not self.at(")"):
                bsp = self.span()
                name = self.ident().text
                self.expect("=")
                bindings.append(s.Arg(name, self.expr(), bsp))
                if self.at(";"):
                    # C-style for (init; cond; update): parsed and refused by the emitter
                    c_style = True
                    depth = 0
                    while not (depth == 0 and self.at(")")):
                        if self.at("("):
                            depth += 1
                        elif self.at(")"):
                            depth -= 1
                        self.take()
                    break
                if not self.accept(","):
                    break
            self.expect(")")
            return s.CompFor(sp, tuple(bindings), self.element(), c_style)
        if t.kind == "kw" and t.text == "if":
            self.take()
            self.expect("(")
            cond = self.expr()
            self.expect(")")
            then = self.element()
            other = self.element() if self.accept("else") else None
            return s.CompIf(sp, cond, then, other)
        return self.expr()


def parse_scad(text: str, file: str) -> tuple[s.Stmt, ...]:
    """Parse OpenSCAD source into statements (``use``/``include`` not yet resolved)."""
    return _Parser(tokenize(text, file), file).program()
