"""cgdsl.grammar.size: the token scan that refuses huge scripts before parsing."""

from __future__ import annotations

import pytest

from cgdsl.errors import SyntaxError_
from cgdsl.grammar import size


def test_counts_tokens_like_the_lexer() -> None:
    shape = size.scan('x = [1, 2.5e3, "a;b"]; // comment ; here\ny = f(x) + -3;\n', "t.cg")
    # x = [ 1 , 2.5e3 , "a;b" ] ; //... y = f ( x ) + - 3 ;
    assert shape.tokens == 21
    assert shape.depth == 1 and shape.chain == 2


def test_refuses_at_the_first_token_over_the_limit() -> None:
    text = "x = 1;\ny = [" + ", ".join(["7"] * 50) + "];\n"
    with pytest.raises(SyntaxError_) as info:
        size.scan(text, "t.cg", max_tokens=20)
    span = info.value.span
    assert (span.file, span.line) == ("t.cg", 2)
    # tokens 1-4 are `x = 1 ;`, 5-7 `y = [`, then 7 , 7 , ...: the 21st is a comma
    assert text.split("\n")[1][span.column - 1] == ","
    assert text.split("\n")[1][: span.column - 1].count("7") == 7


def test_recursion_error_names_the_longer_problem() -> None:
    chain = "a = 1;\nb = 1" + " + 1" * 100 + ";\n"
    err = size.recursion_error(chain, "t.cg", size.scan(chain, "t.cg"))
    assert "too long" in err.message and err.span.line == 2 and err.span.column == 1
    deep = "a = " + "[" * 100 + "]" * 100 + ";\n"
    err = size.recursion_error(deep, "t.cg", size.scan(deep, "t.cg"))
    assert "100 levels" in err.message
