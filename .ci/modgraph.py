"""The module graph of a Rust crate, read from its source: which file's module refers to which.

A reference is a path that starts at `crate`, `self` or `super` (in a `use` tree or in code),
or a `use` of a child module by its bare name; it is resolved to the longest prefix that is a
file's module, following `use` imports (re-exports included) of the module it lands in, so
`super::Thing` that a folder's mod.rs imports from a sibling counts as a reference to that
sibling. Imported by house.py."""

import pathlib
import re

IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def strip(text: str) -> str:
    """The text with comments blanked and every string and char literal emptied; newlines kept."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            i = n if j < 0 else j
        elif text.startswith("/*", i):
            depth, i = 1, i + 2
            while i < n and depth:
                if text.startswith("/*", i):
                    depth, i = depth + 1, i + 2
                elif text.startswith("*/", i):
                    depth, i = depth - 1, i + 2
                else:
                    if text[i] == "\n":
                        out.append("\n")
                    i += 1
        elif c == "r" and re.match(r'r#*"', text[i:i + 10]) and not (i and re.match(r"\w", text[i - 1])):
            hashes = re.match(r"r(#*)\"", text[i:]).group(1)
            end = text.find('"' + hashes, i + len(hashes) + 2)
            end = n if end < 0 else end
            out.append('""' + "\n" * text.count("\n", i, end))
            i = end + 1 + len(hashes)
        elif c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            out.append('""' + "\n" * text.count("\n", i, j))
            i = j + 1
        elif c == "'":
            m = re.match(r"'(\\(x[0-9a-fA-F]{2}|u\{[0-9a-fA-F]+\}|.)|[^\\'])'", text[i:i + 14])
            if m:
                out.append("''")
                i += m.end()
            else:
                out.append(c)
                i += 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def use_paths(tree: str):
    """The paths of a `use` tree (`a::{b, c::{d as e}, *}`), each a list of segments, with the
    name it binds (None for a glob)."""
    tree = re.sub(r"\s*(::|[{},])\s*", r"\1", re.sub(r"\s+", " ", tree)).strip()

    def expand(prefix, s):
        depth, parts, start = 0, [], 0
        for k, ch in enumerate(s):
            if ch == "{":
                depth += 1
            elif ch == "}":
                depth -= 1
            elif ch == "," and depth == 0:
                parts.append(s[start:k])
                start = k + 1
        parts.append(s[start:])
        for part in parts:
            if not part:
                continue
            brace = part.find("{")
            if brace >= 0:
                head = [x for x in part[:brace].split("::") if x]
                yield from expand(prefix + head, part[brace + 1:part.rindex("}")])
                continue
            alias = None
            if " as " in part:
                part, alias = part.split(" as ")
                alias = None if alias == "_" else alias
            segs = prefix + [x for x in part.split("::") if x]
            if segs and segs[-1] == "*":
                yield segs[:-1], None
            elif segs and segs[-1] == "self":
                yield segs[:-1], alias or segs[-2]
            else:
                yield segs, alias or segs[-1]

    yield from expand([], tree)


class Crate:
    """The file modules of one crate (its root lib.rs or main.rs in `src`)."""

    def __init__(self, src: pathlib.Path, root_file: str = "lib.rs"):
        self.src = src
        self.files = {}  # module path (tuple) -> file
        for path in sorted(src.rglob("*.rs")):
            rel = path.relative_to(src)
            if rel.parts[0] == "bin" or (len(rel.parts) == 1 and rel.name in ("lib.rs", "main.rs") and rel.name != root_file):
                continue
            parts = list(rel.with_suffix("").parts)
            if parts[-1] == "mod" or (len(parts) == 1 and parts[0] == root_file[:-3]):
                parts = parts[:-1]
            self.files[tuple(parts)] = path
        self.text = {m: strip(p.read_text()) for m, p in self.files.items()}
        self.imports = {m: self._imports(m) for m in self.files}

    def _uses(self, module):
        """(inline module path, use tree) for each `use` of the file."""
        text = self.text[module]
        for m in re.finditer(r"\buse\s+([^;]*);", text):
            yield self._scope(module, m.start()), m.group(1)

    def _scope(self, module, at):
        """The module path at an offset of a file: the file's module and the inline modules
        (`mod name { ... }`) open there; a name is None for a `#[cfg(test)]` module."""
        text = self.text[module][:at]
        stack, depth = [], 0
        for m in re.finditer(r"(#\[cfg\(test\)\]\s*)?\bmod\s+(\w+)\s*\{|\{|\}", text):
            tok = m.group(0)
            if m.group(2):
                depth += 1
                stack.append((None if m.group(1) else m.group(2), depth))
            elif tok == "{":
                depth += 1
            else:
                if stack and stack[-1][1] == depth:
                    stack.pop()
                depth -= 1
        return tuple(module) + tuple(name for name, _ in stack)

    def test_only(self, module):
        """Whether a file's module is compiled for tests only (`#[cfg(test)] mod name;`)."""
        for k in range(1, len(module) + 1):
            parent = self.text.get(tuple(module[: k - 1]), "")
            if re.search(rf"#\[cfg\(test\)\]\s*(pub(\([^)]*\))?\s+)?mod\s+{module[k - 1]}\s*;", parent):
                return True
        return False

    def _absolute(self, scope, segs):
        """The absolute segments of a path written in `scope`, or None for another crate's."""
        if not segs:
            return None
        head = segs[0]
        if head == "crate":
            return list(segs[1:])
        if head in ("self", "super"):
            base = list(scope)
            k = 0
            while k < len(segs) and segs[k] in ("self", "super"):
                if segs[k] == "super":
                    if not base:
                        return None
                    base.pop()
                k += 1
            return base + list(segs[k:])
        if tuple(scope) + (head,) in self.files or re.search(
            rf"\bmod\s+{head}\s*[;{{]", self.text.get(tuple(scope), "")
        ):
            return list(scope) + list(segs)
        return None

    def _imports(self, module):
        names = {}
        for scope, tree in self._uses(module):
            if tuple(scope) != tuple(module):
                continue
            for segs, name in use_paths(tree):
                path = self._absolute(scope, segs)
                if path is not None and name is not None:
                    names[name] = path
        return names

    def resolve(self, path, depth=0):
        """The file module that an absolute path lands in, following imports."""
        for k in range(len(path), -1, -1):
            module = tuple(path[:k])
            if module in self.files:
                if k < len(path) and depth < 8:
                    target = self.imports[module].get(path[k])
                    if target is not None and target != list(path[: k + 1]):
                        return self.resolve(target + list(path[k + 1:]), depth + 1)
                return module
        return ()

    def edges(self):
        """Every (from file module, to file module) reference between two different files."""
        found = set()
        for module in self.files:
            text = self.text[module]
            refs = []
            for scope, tree in self._uses(module):
                for segs, _ in use_paths(tree):
                    refs.append((scope, segs))
            for m in re.finditer(r"(?<![\w:])(crate|super|self)((?:::\w+)+)", text):
                segs = [m.group(1)] + [s for s in m.group(2).split("::") if s]
                refs.append((self._scope(module, m.start()), segs))
            if self.test_only(module):
                continue
            for scope, segs in refs:
                if None in scope:
                    continue
                path = self._absolute(scope, segs)
                if path is None:
                    continue
                target = self.resolve(path)
                if target != module and target in self.files:
                    found.add((module, target))
        return found


def circles(crate: Crate):
    """Each import circle between the children of one folder: (folder, [child, ..., child])."""
    edges = crate.edges()
    folders = {m for m in crate.files if any(len(o) == len(m) + 1 and o[: len(m)] == m for o in crate.files)}
    found = []
    for folder in sorted(folders):
        k = len(folder)
        graph = {}
        for a, b in edges:
            if len(a) > k and len(b) > k and a[:k] == folder and b[:k] == folder and a[k] != b[k]:
                graph.setdefault(a[k], set()).add(b[k])
        for cycle in _cycles(graph):
            found.append((folder, cycle))
    return found, edges


def _cycles(graph):
    """One cycle for each strongly connected component of more than one node (Tarjan)."""
    index, low, stack, on, comps = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(set(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    for comp in comps:
        start = min(comp)
        # The shortest way back to the start, through the component only.
        prev, queue = {start: None}, [start]
        while queue:
            v = queue.pop(0)
            for w in sorted(graph.get(v, ())):
                if w in comp and w not in prev:
                    prev[w] = v
                    queue.append(w)
        back = min((v for v in comp if start in graph.get(v, ())), key=lambda v: _dist(prev, v))
        path, v = [], back
        while v is not None:
            path.append(v)
            v = prev[v]
        yield list(reversed(path)) + [start]


def _dist(prev, v):
    d = 0
    while prev[v] is not None:
        v, d = prev[v], d + 1
    return d
