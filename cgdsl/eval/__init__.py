"""cgdsl.eval: values, environments, the builtin library and diagnostics.

Turns an AST into an evaluated model by calling the kernel and the geometry
adapters. Must not import lark directly (only through cgdsl.grammar).
"""
