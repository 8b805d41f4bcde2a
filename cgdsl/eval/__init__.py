"""cgdsl.eval: values, environments, the builtin library and diagnostics.

Turns an AST into an evaluated model by calling the kernel and the geometry
adapters. Must not import lark directly (only through cgdsl.grammar).

Modules:
    registry     the builtin contract: ``@builtin``, ``Ctx``, ``Function``, ``@member``.
    values       script values in Python (Record, Namespace), ``show``/``type_name``.
    evaluator    the eager evaluator (``Interpreter``, ``EvalResult``, limits).
    statements, expressions, calls, operators
                 the Interpreter's parts (mixins), one concern each.
    results, scopes, guarded
                 run records and ``Limits``; closures and scopes; ``guarded_call``.
    diagnostics  ``FILE:LINE:COL: error: ...`` rendering with source line and caret.
    build        writing a result's exports (all or nothing, confined to the folder).
    members      ``poly.points``, ``mesh.faces``, ``solid.volume``... on model values.
    reference    the Markdown builtin reference (docs/language.md).
    builtins/    core builtins here; one module per domain area beside it.
    surfaces     the subdivision scheme registry (subdivision area).
"""
