#!/usr/bin/env python3
"""Check that every relative link and image in README.md and docs/*.md resolves to a file in the repository
(and, for a #fragment, to a heading of the target page). Links to other sites (http:, https:, mailto:) are not
followed. Exit status 1 when any link is broken; each broken link is printed as FILE:LINE: TARGET."""
import glob, os, re, sys

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
link = re.compile(r'!?\[[^\]]*\]\(([^)\s]+)\)')

def anchors(path):
    out = set()
    in_code = False
    for line in open(path, encoding='utf-8'):
        if line.startswith('```'):
            in_code = not in_code
        if in_code or not line.startswith('#'):
            continue
        text = line.lstrip('#').strip().lower()
        text = re.sub(r'[^\w\- ]', '', text)
        out.add(text.replace(' ', '-'))
    return out

bad = 0
files = [os.path.join(root, 'README.md')] + sorted(glob.glob(os.path.join(root, 'docs', '*.md')))
for f in files:
    in_code = False
    for n, line in enumerate(open(f, encoding='utf-8'), 1):
        if line.startswith('```'):
            in_code = not in_code
        if in_code:
            continue
        for target in link.findall(line):
            if re.match(r'[a-z]+:', target):
                continue
            path, _, frag = target.partition('#')
            dest = os.path.normpath(os.path.join(os.path.dirname(f), path)) if path else f
            ok = os.path.exists(dest) and dest.startswith(root + os.sep)
            if ok and frag and dest.endswith('.md'):
                ok = frag in anchors(dest)
            if not ok:
                bad += 1
                print(f'{os.path.relpath(f, root)}:{n}: {target}')
print(f'{len(files)} files checked, {bad} broken links')
sys.exit(1 if bad else 0)
