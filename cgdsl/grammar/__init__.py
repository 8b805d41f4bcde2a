"""cgdsl.grammar: the .cg grammar, the parser and the AST.

Depends on lark and :mod:`cgdsl.errors` only; must not import eval, kernel or the
geometry adapters.
"""
