#!/usr/bin/env python3
"""Module dependency graph of src/ from its crate:: / super:: paths (use lines and inline paths; comments, strings and
#[cfg(test)] modules left out; a re-exported item counts as its defining module). Usage: module_deps.py [SRC]
[cycles | app | top | pairs]: the cycles (file modules and top-level modules), the app modules' uses of one another,
the top-level edges with examples, or the top-level modules that use each other."""
import os, re, sys
from collections import defaultdict

ROOT = sys.argv[1] if len(sys.argv) > 1 else "src"
files = {}
for d, _, fs in os.walk(ROOT):
    for f in fs:
        if f.endswith(".rs"):
            p = os.path.join(d, f)
            rel = os.path.relpath(p, ROOT)[:-3].split(os.sep)
            if rel in (["lib"], ["main"]):
                continue
            if rel[-1] == "mod":
                rel = rel[:-1]
            files["::".join(rel)] = p
mods = set(files)

def strip_comments(s):
    """Drop comments, string and char literals (raw strings included) in one pass."""
    out, i, n = [], 0, len(s)
    while i < n:
        c = s[i]
        if s.startswith("//", i):
            j = s.find("\n", i); i = n if j < 0 else j
        elif s.startswith("/*", i):
            j = s.find("*/", i + 2); i = n if j < 0 else j + 2
        elif c == "r" and re.match(r'r#*"', s[i:]) and (i == 0 or not (s[i-1].isalnum() or s[i-1] == "_")):
            m = re.match(r'r(#*)"', s[i:]); end = '"' + m.group(1)
            j = s.find(end, i + len(m.group(0))); i = n if j < 0 else j + len(end); out.append('""')
        elif c == '"':
            j = i + 1
            while j < n and s[j] != '"':
                j += 2 if s[j] == "\\" else 1
            i = j + 1; out.append('""')
        elif c == "'" and re.match(r"'(?:\\.[^']*|[^\\'])'", s[i:]):
            m = re.match(r"'(?:\\.[^']*|[^\\'])'", s[i:]); i += len(m.group(0)); out.append("' '")
        else:
            out.append(c); i += 1
    return "".join(out)

def test_file_mods(src, mod):
    out = set()
    for m in re.finditer(r"#\[cfg\(test\)\]\s*(?:#\[[^\]]*\]\s*)*(?:pub(?:\([^)]*\))?\s+)?mod\s+(\w+)\s*;", src):
        out.add(f"{mod}::{m.group(1)}" if mod else m.group(1))
    return out

def drop_inline_test_mods(src):
    while True:
        m = re.search(r"#\[cfg\(test\)\]\s*(?:#\[[^\]]*\]\s*)*(?:pub(?:\([^)]*\))?\s+)?mod\s+\w+\s*\{", src)
        if not m:
            return src
        i, depth = m.end(), 1
        while depth and i < len(src):
            depth += {"{": 1, "}": -1}.get(src[i], 0)
            i += 1
        src = src[: m.start()] + src[i:]

excluded = set()
texts = {}
for mod, p in files.items():
    raw = strip_comments(open(p).read())
    excluded |= test_file_mods(raw, mod)
    texts[mod] = drop_inline_test_mods(raw)
# children of excluded test modules are excluded too
excluded = {m for m in mods if any(m == e or m.startswith(e + "::") for e in excluded)}

def expand_use(body):
    """Flatten `a::{b, c::{d}}` into paths."""
    body = body.strip()
    m = re.match(r"^(.*?)\{(.*)\}$", body, re.S)
    if not m:
        return [body]
    prefix, inner = m.group(1), m.group(2)
    parts, depth, cur = [], 0, ""
    for ch in inner:
        if ch == "," and depth == 0:
            parts.append(cur); cur = ""; continue
        depth += ch == "{"; depth -= ch == "}"
        cur += ch
    parts.append(cur)
    return [q for part in parts if part.strip() for q in expand_use(prefix + part.strip())]

DEF = re.compile(r"\bpub(?:\([^)]*\))?\s+(?:unsafe\s+)?(?:struct|enum|fn|const|type|trait|static|union|mod)\s+(\w+)")
defined = {m: set(DEF.findall(t)) for m, t in texts.items()}
reexp = {}   # module -> list of (name or '*', full path)
for m, t in texts.items():
    lst = []
    for u in re.finditer(r"\bpub(?:\([^)]*\))?\s+use\s+([^;]*);", t):
        for p in expand_use(u.group(1)):
            p = p.strip()
            am = re.search(r"\s+as\s+(\w+)$", p)
            name = am.group(1) if am else p.split("::")[-1].strip()
            p = re.sub(r"\s+as\s+\w+$", "", p)
            lst.append((name, p))
    reexp[m] = lst

def base_of(mod, segs):
    base = mod.split("::") if mod else []
    if segs[0] == "crate":
        return [], segs[1:]
    if segs[0] in ("super", "self"):
        cur = list(base)
        while segs and segs[0] in ("super", "self"):
            if segs[0] == "super":
                cur = cur[:-1]
            segs = segs[1:]
        return cur, segs
    # a path relative to mod (a child module, as in `pub use schema::*`)
    return list(base), segs

def item_home(m, name, depth=0):
    """The module that defines `name`, seen from module m (following pub use)."""
    if depth > 8 or name in defined.get(m, ()):
        return m
    for n, p in reexp.get(m, []):
        segs = [x.strip() for x in p.split("::") if x.strip()]
        if n == name or (n == "*" and segs[-1] == "*"):
            cur, rest = base_of(m, segs)
            rest = [x for x in rest if x != "*"]
            if n == "*":
                t = walk(cur, rest)
                if t and name in defined.get(t, ()) | {x for x, _ in reexp.get(t, [])}:
                    return item_home(t, name, depth + 1)
            else:
                t = walk(cur, rest[:-1])
                if t:
                    return item_home(t, rest[-1], depth + 1)
    return m

def walk(cur, segs):
    node = "::".join(cur)
    if node and node not in mods:
        return None
    for i, sgm in enumerate(segs):
        nxt = (node + "::" + sgm) if node else sgm
        if nxt in mods:
            node = nxt
            continue
        return item_home(node, sgm) if node else None
    return node or None

def resolve(mod, path):
    segs = [re.sub(r"\s+as\s+\w+$", "", s.strip()) for s in path.split("::") if s.strip()]
    segs = [s for s in segs if s not in ("*", "self")] if segs and segs[0] not in ("self",) else segs
    if not segs or segs[0] not in ("crate", "super", "self"):
        return None
    cur, rest = base_of(mod, segs)
    return walk(cur, rest)

edges = defaultdict(set)
for mod, src in texts.items():
    if mod in excluded:
        continue
    paths = []
    for m in re.finditer(r"\buse\s+((?:crate|super|self)\b[^;]*);", src):
        paths += expand_use(m.group(1))
    for m in re.finditer(r"(?<![\w:])((?:crate|super)(?:::\w+)+)", src):
        paths.append(m.group(1))
    for p in paths:
        t = resolve(mod, p)
        if t and t != mod and t not in excluded and not t.startswith(mod + "::"):
            edges[mod].add(t)

def sccs(nodes, E):
    idx, low, st, on, out, c = {}, {}, [], set(), [], [0]
    sys.setrecursionlimit(10000)
    def go(v):
        idx[v] = low[v] = c[0]; c[0] += 1; st.append(v); on.add(v)
        for w in E.get(v, ()):
            if w not in idx:
                go(w); low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], idx[w])
        if low[v] == idx[v]:
            comp = []
            while True:
                w = st.pop(); on.discard(w); comp.append(w)
                if w == v: break
            if len(comp) > 1: out.append(sorted(comp))
    for v in sorted(nodes):
        if v not in idx: go(v)
    return out

def short_cycle(comp, E):
    # one shortest cycle through the first node, for the report
    from collections import deque
    s = comp[0]; prev = {s: None}; q = deque([s]); cs = set(comp)
    while q:
        v = q.popleft()
        for w in sorted(E.get(v, ())):
            if w not in cs: continue
            if w == s:
                path = [v]
                while prev[path[-1]] is not None: path.append(prev[path[-1]])
                return list(reversed(path)) + [s]
            if w not in prev:
                prev[w] = v; q.append(w)

nodes = [m for m in mods if m not in excluded]
top = lambda m: m.split("::")[0]
tedges = defaultdict(set)
for a, bs in edges.items():
    for b in bs:
        if top(a) != top(b):
            tedges[top(a)].add(top(b))

what = sys.argv[2] if len(sys.argv) > 2 else "cycles"
if what == "app":
    for m in sorted(nodes):
        if m.startswith("app"):
            print(f"{m:22} -> {', '.join(sorted(t for t in edges[m] if t.startswith('app')))}")
    sys.exit()
if what == "cycles":
  print("module-level cycles (file modules):")
  for comp in sccs(nodes, edges):
      print("  SCC:", ", ".join(comp))
      print("    e.g.", " -> ".join(short_cycle(comp, edges)))
  print("top-level cycles:")
  for comp in sccs({top(m) for m in nodes}, tedges):
      print("  SCC:", ", ".join(comp))
      print("    e.g.", " -> ".join(short_cycle(comp, tedges)))
if what == "top":
    for a in sorted(tedges):
        for b in sorted(tedges[a]):
            ex = sorted(f"{x}->{y}" for x in edges for y in edges[x] if top(x) == a and top(y) == b)
            print(f"{a:10} -> {b:10} via {', '.join(ex[:4])}{' ...' if len(ex) > 4 else ''}")
if what in ("cycles", "pairs"):
    print("top-level mutual pairs:")
    for a in sorted(tedges):
        for b in sorted(tedges[a]):
            if a < b and a in tedges.get(b, ()):
                ab = sorted(f"{x}->{y}" for x in edges for y in edges[x] if top(x) == a and top(y) == b)
                ba = sorted(f"{x}->{y}" for x in edges for y in edges[x] if top(x) == b and top(y) == a)
                print(f"  {a} <-> {b}: {', '.join(ab[:3])} | {', '.join(ba[:3])}")
