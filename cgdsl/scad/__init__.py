"""OpenSCAD to .cg: a translator of OpenSCAD's language into readable cgdsl scripts.

``parser`` reads OpenSCAD source with its own tokenizer and recursive-descent parser (not
lark, not cgdsl's grammar) into the small AST of ``syntax``; ``emit`` writes .cg text that
uses only what cgdsl has (checked against the builtin registry), and refuses the rest
with ``FILE:LINE:COL`` and the construct's name (:class:`TranslateError`);
``command`` is ``cgdsl from-scad``.

Role: a front end beside ``cgdsl.grammar``; it produces text and never evaluates it.
Must not import lark, cgdsl.grammar, cgdsl.kernel or cgdsl.geometry.
"""

from __future__ import annotations

from cgdsl.scad.emit import translate_file, translate_source
from cgdsl.scad.syntax import TranslateError

__all__ = ["translate_file", "translate_source", "TranslateError"]
