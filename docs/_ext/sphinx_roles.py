"""A griffe extension for the API reference: the docstrings' Sphinx markup, read as Markdown.

maglevsim's docstrings are numpydoc, with Sphinx's cross-reference roles (``:func:`simulate```,
``:class:`~maglevsim.Parameters```, ``:mod:`.schema```) and literal blocks introduced by ``::``.
mkdocstrings renders Markdown, where both would show as typed. This extension, loaded by
``mkdocs.yml``, rewrites each docstring of the package once it is loaded:

- a role whose target is an object of the package (looked up as Sphinx would: relative to the
  object, its class, its module, then from the package's top) becomes a cross-reference to it,
  shown as ``simulate`` (the last component with ``~``); a role naming an object of the package
  that does not exist (a dotted path from the package, or a relative one) is a warning, so ``mkdocs build --strict`` fails on it;
- a role naming anything else (numpy, scipy, the standard library) is shown as code;
- ``text::`` before an indented block becomes ``text:`` (the block stays an indented code block).

The cross-references are autorefs' optional ones: an object that exists but has no page of its own
(a private module, a helper not in any ``__all__``) is shown as code rather than failing the build.
"""

from __future__ import annotations

import html
import re

import griffe

__all__ = ["SphinxRoles"]

_log = griffe.logger            # mkdocs counts griffe's warnings: --strict fails on them
ROLE = re.compile(r":(?:py:)?(?P<role>func|class|mod|meth|attr|data|exc|obj|const|term):`(?P<target>[^`]+)`")
LITERAL = re.compile(r"(?<=\S)::[ \t]*$", flags=re.MULTILINE)
ALONE = re.compile(r"^[ \t]*::[ \t]*$", flags=re.MULTILINE)


class SphinxRoles(griffe.Extension):
    """Rewrite the Sphinx roles and ``::`` blocks of every docstring of a package once it is loaded."""

    def on_package(self, *, pkg: griffe.Module, **kwargs) -> None:  # noqa: D102
        self._walk(pkg, pkg, set())

    def _walk(self, obj, pkg: griffe.Module, seen: set) -> None:
        if obj.path in seen:
            return
        seen.add(obj.path)
        if obj.docstring is not None:
            obj.docstring.value = self._rewrite(obj.docstring.value, obj, pkg)
        for member in list(obj.members.values()):
            if not member.is_alias:
                self._walk(member, pkg, seen)

    def _rewrite(self, text: str, obj, pkg: griffe.Module) -> str:
        text = ALONE.sub("", LITERAL.sub(":", text))
        return ROLE.sub(lambda m: self._role(m, obj, pkg), text)

    def _role(self, match: re.Match, obj, pkg: griffe.Module) -> str:
        target = match["target"].strip()
        explicit = re.match(r"^(?P<title>.*?)\s*<(?P<target>[^>]+)>$", target)        # :func:`title <target>`
        title = explicit["title"] if explicit else None
        target = explicit["target"] if explicit else target
        short = target.startswith("~")
        target = target.lstrip("~").removesuffix("()")
        shown = title or (target.rsplit(".", 1)[-1] if short else target.lstrip("."))
        code = f"<code>{html.escape(shown)}</code>"
        if match["role"] == "term":
            return code
        found = self._resolve(target, obj, pkg)
        if found is None:
            if target.startswith(".") or target == pkg.name or target.startswith(pkg.name + "."):
                _log.warning(f"{obj.path}: :{match['role']}:`{match['target']}` names nothing in {pkg.name}")
            return code
        return f'<autoref identifier="{found}" optional>{code}</autoref>'

    @staticmethod
    def _lookup(path: str, pkg: griffe.Module):
        try:
            return pkg.modules_collection[path]
        except (KeyError, ValueError, AttributeError, griffe.AliasResolutionError, griffe.CyclicAliasError):
            return None

    def _resolve(self, target: str, obj, pkg: griffe.Module) -> str | None:
        module = obj if obj.is_module else obj.module
        if target.startswith("."):
            dots = len(target) - len(target.lstrip("."))
            rest = target[dots:]
            bases = [module]
            for _ in range(dots - 1):
                bases = [b.parent for b in bases if b.parent is not None]
            bases += [b.parent for b in bases if b.parent is not None]
            candidates = [f"{b.path}.{rest}" for b in bases]
        else:
            scopes = []
            o = obj
            while o is not None:
                scopes.append(o.path)
                o = o.parent
            candidates = [f"{s}.{target}" for s in scopes] + [target]
        for path in candidates:
            if self._lookup(path, pkg) is not None:
                return path
        return None
